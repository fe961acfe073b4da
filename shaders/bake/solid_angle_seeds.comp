#version 430
// Solid-angle propagation, level 0: the clipped part of each triangle in each cell it
// touches, summed per cell: the cell gets, in fixed point by uint atomicAdd (two's complement
// for the signed channels), the part's area vector a (grid units), its area, the area tensor
// S += |a|, T += a a^T / |a|, and area * centroid from the cell's low corner (the layout of
// aogpu.solid_angle.VEC4_PER_CELL). Mirrors aogpu.reference.propagate_tensor.tensor_seeds.
// Two passes over the
// columns voxeliser's upload (voxelize_columns.comp):
//   SA_SEED_PASS 0, one invocation per triangle: a triangle strictly inside one cell (most of
//     a fine mesh's) is added whole, with no clipping; every other triangle's (triangle,
//     grid column) pairs are appended to a list;
//   SA_SEED_PASS 1, one invocation per listed pair: per touched cell of the column the
//     triangle is clipped to the cell (Sutherland-Hodgman, six faces).
// Split so the clipper, and a SIMD group's slowest lane, are paid only by the triangles that
// need them. SA_OWN 1 also adds each part's exact solid angle at its cell's centre to the
// volume grid's part buffer (solid_angle_own.glsl).
#include "bake/voxelize_common.glsl"
#include "bake/polygon_clip.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 2) readonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
layout(std430, binding = 0) buffer Sums { uint sums[]; };                     // [cell][16], fixed point
#define PAIR_LIST_BINDING 4
#include "bake/pair_list.glsl"

#ifndef AO_TWO_SIDED
#define AO_TWO_SIDED 0
#endif
#ifndef SA_SEED_PASS
#define SA_SEED_PASS 1
#endif
#ifndef SA_OWN
#define SA_OWN 0   // 1: also each cell's own surface, exactly (composition "visibility-finer-own")
#endif
#if SA_OWN
#include "bake/solid_angle_part.glsl"
layout(std430, binding = 5) buffer Parts { SolidAnglePart parts[]; };  // the volume grid's sums
#include "bake/solid_angle_part_add.glsl"
layout(std430, binding = 6) buffer Reach { uint reach[]; };            // solid_angle_scatter.comp's
#include "bake/solid_angle_own.glsl"
#endif

uniform int u_triangles;
uniform float u_fixed_scale;


// depthOf(p, axis) comes from bake/voxelize_common.glsl.

// value (either sign) in fixed point, rounded half up: the sums' words are two's complement,
// so a negative addend wraps as it should, and a signed channel reads back through int().
void addFixed(int base, int channel, float value)
{
    int q = int(floor(value * u_fixed_scale + 0.5));
    if (q != 0)
        atomicAdd(sums[base + channel], uint(q));
}

// One triangle of a (clipped) polygon into its area vector, area and moment.
void addTriangle(vec3 p0, vec3 p1, vec3 p2, inout vec3 areaVec, inout float area, inout vec3 moment)
{
    vec3 cr = 0.5 * cross(p1 - p0, p2 - p0);
    float ai = length(cr);
    areaVec += cr;
    area += ai;
    moment += ai * (p0 + p1 + p2) * (1.0 / 3.0);
}

// One part (the triangle's piece in the cell) into the cell's sums: a, A, T and S, moment.
void addToCell(ivec3 cell, vec3 areaVec, float area, vec3 moment)
{
    if (area <= 0.0)
        return;
    int base = ((cell.z * u_res.y + cell.y) * u_res.x + cell.x) * 16;
    float s = length(areaVec);
    float inv = s > 0.0 ? 1.0 / s : 0.0;
    vec3 tDiag = areaVec * areaVec * inv;
    vec3 tOff = vec3(areaVec.x * areaVec.y, areaVec.x * areaVec.z, areaVec.y * areaVec.z) * inv;
#if AO_TWO_SIDED
    // Two coincident faces, a and -a: no net area, the tensor twice.
    vec3 net = vec3(0.0);
    tDiag *= 2.0;
    tOff *= 2.0;
    s *= 2.0;
#else
    vec3 net = areaVec;
#endif
    vec3 m = moment - area * vec3(cell);  // area * (centroid - corner)
    for (int i = 0; i < 3; ++i) {
        addFixed(base, i, net[i]);
        addFixed(base, 4 + i, tDiag[i]);
        addFixed(base, 8 + i, tOff[i]);
        addFixed(base, 12 + i, max(m[i], 0.0));
    }
    addFixed(base, 3, area);
    addFixed(base, 7, s);
}

#if SA_SEED_PASS == 0
void main()
{
    uint tri = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (tri >= uint(u_triangles))
        return;
    Triangle t = tris[tri];
    // Strictly inside: a corner on a cell face may give a neighbour a (degenerate or, in the
    // face's plane, whole) share through the clipper, so such triangles take that path.
    ivec3 cell;
    if (insideOneCell(t.a.xyz, t.b.xyz, t.c.xyz, cell)) {
        vec3 areaVec = vec3(0.0);
        float area = 0.0;
        vec3 moment = vec3(0.0);
        addTriangle(t.a.xyz, t.b.xyz, t.c.xyz, areaVec, area, moment);
        addToCell(cell, areaVec, area, moment);
#if SA_OWN
        if (area > 0.0)
            addOwnCell(cell, (cell.z * u_res.y + cell.y) * u_res.x + cell.x,
                       Polygon(t.a.xyz, t.b.xyz, t.c.xyz, vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0),
                               vec3(0.0), 3), t.a.xyz, t.b.xyz, t.c.xyz);
#endif
        return;
    }
    listPairs(tri);
}
#else
void main()
{
    int lo;
    Triangle t;
    ivec2 pix;
    if (!listedPair(lo, t, pix))
        return;
    int axis = int(t.a.w);
    vec3 a = t.a.xyz, b = t.b.xyz, c = t.c.xyz;

    // The column's cells the triangle can reach (as voxelizeColumn): its depth range.
    int depthRes = int(depthOf(vec3(u_res), axis));
    int k0 = max(int(ceil(min(depthOf(a, axis), min(depthOf(b, axis), depthOf(c, axis))))) - 1, 0);
    int k1 = min(int(floor(max(depthOf(a, axis), max(depthOf(b, axis), depthOf(c, axis))))), depthRes - 1);
    for (int k = k0; k <= k1; ++k) {
        ivec3 cell = cellFromPlane(pix, k, axis);
        if (!triangleTouchesBox(vec3(cell) + 0.5, 0.5, a, b, c))
            continue;
        Polygon poly = Polygon(a, b, c, vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), 3);
        for (int plane = 0; plane < 6; ++plane) {
            int ax = plane >> 1;
            bool top = (plane & 1) == 1;
            float bound = float(cell[ax]) + float(plane & 1);
            float sgn = top ? -1.0 : 1.0;
            bool closed = !top || cell[ax] == u_res[ax] - 1;  // half-open cells, the last one closed
            // A plane all three corners are inside of leaves the polygon as it is.
            if (insidePlane(min((a[ax] - bound) * sgn, min((b[ax] - bound) * sgn, (c[ax] - bound) * sgn)), closed))
                continue;
            poly = clipped(poly, ax, bound, sgn, closed);
        }
        vec3 areaVec = vec3(0.0);
        float area = 0.0;
        vec3 moment = vec3(0.0);
        // The fan from corner 0, as many triangles as the polygon has corners less 2.
        if (2 < poly.count) addTriangle(poly.v0, poly.v1, poly.v2, areaVec, area, moment);
        if (3 < poly.count) addTriangle(poly.v0, poly.v2, poly.v3, areaVec, area, moment);
        if (4 < poly.count) addTriangle(poly.v0, poly.v3, poly.v4, areaVec, area, moment);
        if (5 < poly.count) addTriangle(poly.v0, poly.v4, poly.v5, areaVec, area, moment);
        if (6 < poly.count) addTriangle(poly.v0, poly.v5, poly.v6, areaVec, area, moment);
        if (7 < poly.count) addTriangle(poly.v0, poly.v6, poly.v7, areaVec, area, moment);
        if (8 < poly.count) addTriangle(poly.v0, poly.v7, poly.v8, areaVec, area, moment);
        addToCell(cell, areaVec, area, moment);
#if SA_OWN
        if (area > 0.0)
            addOwnCell(cell, (cell.z * u_res.y + cell.y) * u_res.x + cell.x, poly, a, b, c);
#endif
    }
}
#endif
