#version 430
// Solid-angle propagation, level 0: the clipped area of each triangle in each cell it
// touches, summed per cell: the cell gets, in fixed point by uint atomicAdd, the positive and
// negative parts of the clipped area vector (grid units), the area, and area * centroid from
// the cell's low corner. Mirrors aogpu.reference.propagate.area_seeds. Two passes over the
// columns voxeliser's upload (voxelize_columns.comp):
//   SA_SEED_PASS 0, one invocation per triangle: a triangle strictly inside one cell (most of
//     a fine mesh's) is added whole, with no clipping; every other triangle's (triangle,
//     grid column) pairs are appended to a list;
//   SA_SEED_PASS 1, one invocation per listed pair: per touched cell of the column the
//     triangle is clipped to the cell (Sutherland-Hodgman, six faces).
// Split so the clipper's arrays, which llvmpipe keeps in scratch memory, and a SIMD group's
// slowest lane are paid only by the triangles that need them.
#include "bake/voxelize_common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 2) readonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
layout(std430, binding = 0) buffer Sums { uint sums[]; };                     // [cell][12], fixed point
#define PAIR_LIST_BINDING 4
#include "bake/pair_list.glsl"

uniform int u_triangles;
uniform float u_fixed_scale;

#ifndef AO_TWO_SIDED
#define AO_TWO_SIDED 0
#endif
#ifndef SA_SEED_PASS
#define SA_SEED_PASS 1
#endif

// depthOf(p, axis) comes from bake/voxelize_common.glsl.

void addFixed(int base, int channel, float value)
{
    uint q = uint(value * u_fixed_scale + 0.5);
    if (q != 0u)
        atomicAdd(sums[base + channel], q);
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

void addToCell(ivec3 cell, vec3 areaVec, float area, vec3 moment)
{
    if (area <= 0.0)
        return;
    int base = ((cell.z * u_res.y + cell.y) * u_res.x + cell.x) * 12;
#if AO_TWO_SIDED
    vec3 pos = abs(areaVec), neg = abs(areaVec);
#else
    vec3 pos = max(areaVec, 0.0), neg = max(-areaVec, 0.0);
#endif
    vec3 m = moment - area * vec3(cell);  // area * (centroid - corner)
    for (int i = 0; i < 3; ++i) {
        addFixed(base, i, pos[i]);
        addFixed(base, 4 + i, neg[i]);
        addFixed(base, 8 + i, max(m[i], 0.0));
    }
    addFixed(base, 3, area);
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
        // Two polygons of up to 9 corners in one array, the one being clipped and its result,
        // which swap halves after each plane instead of being copied back: llvmpipe keeps the
        // array in scratch memory, and the copy made the clipper 2x slower.
        vec3 poly[18];
        poly[0] = a; poly[1] = b; poly[2] = c;
        int count = 3;
        int src = 0;
        for (int plane = 0; plane < 6; ++plane) {
            int ax = plane >> 1;
            float bound = float(cell[ax]) + float(plane & 1);
            float sgn = (plane & 1) == 0 ? 1.0 : -1.0;
            // A plane all three corners are inside of leaves the polygon as it is.
            if (min((a[ax] - bound) * sgn, min((b[ax] - bound) * sgn, (c[ax] - bound) * sgn)) >= 0.0)
                continue;
            int dst = 9 - src;
            int n = 0;
            // Each corner is read once: an edge's end is the next edge's start.
            vec3 p = poly[src];
            float dp = (p[ax] - bound) * sgn;
            vec3 first = p;
            for (int i = 0; i < count; ++i) {
                vec3 q = i + 1 < count ? poly[src + i + 1] : first;
                float dq = (q[ax] - bound) * sgn;
                if (dp >= 0.0 && n < 9)
                    poly[dst + n++] = p;
                if ((dp >= 0.0) != (dq >= 0.0) && n < 9)
                    poly[dst + n++] = p + (dp / (dp - dq)) * (q - p);
                p = q;
                dp = dq;
            }
            count = n;
            src = dst;
        }
        vec3 areaVec = vec3(0.0);
        float area = 0.0;
        vec3 moment = vec3(0.0);
        for (int i = 1; i + 1 < count; ++i)
            addTriangle(poly[src], poly[src + i], poly[src + i + 1], areaVec, area, moment);
        addToCell(cell, areaVec, area, moment);
    }
}
#endif
