// Shared by the voxelisation stages: the dominant-axis projection and an exact, closed
// triangle/box overlap test (separating axes, Akenine-Moeller 2001). Closed means a
// triangle that only touches a cell's boundary counts as overlapping it, so a face lying
// exactly on a cell plane covers the cells on both sides. aogpu/reference/voxelize.py
// implements the same test in float64.
#include "lib/conventions.glsl"

uniform ivec3 u_res;  // (nx, ny, nz)

// One triangle of the columns layout (aogpu.voxelize: the host or GPU triangle setup writes
// these, voxelize_columns.comp and the passes over its pairs read them).
struct Triangle {
    vec4 a;      // xyz: corner in grid coordinates; w: projection axis (0, 1, 2)
    vec4 b;      // xyz: corner; w: first column u
    vec4 c;      // xyz: corner; w: first column v
    vec4 n;      // xyz: unit normal in mesh space; w: number of columns along u
};

// Axis 0 (x dominant) -> (y, z); axis 1 -> (z, x); axis 2 -> (x, y).
vec2 projectToPlane(vec3 p, int axis)
{
    return axis == 0 ? p.yz : (axis == 1 ? p.zx : p.xy);
}

ivec3 cellFromPlane(ivec2 uv, int w, int axis)
{
    return axis == 0 ? ivec3(w, uv.x, uv.y) : (axis == 1 ? ivec3(uv.y, w, uv.x) : ivec3(uv.x, uv.y, w));
}

bool axisSeparates(vec3 axisDir, vec3 v0, vec3 v1, vec3 v2, float halfSize)
{
    float p0 = dot(axisDir, v0), p1 = dot(axisDir, v1), p2 = dot(axisDir, v2);
    float r = halfSize * (abs(axisDir.x) + abs(axisDir.y) + abs(axisDir.z));
    return min(p0, min(p1, p2)) > r || max(p0, max(p1, p2)) < -r;
}

// Does triangle (a, b, c) meet the closed cube of half-size h centred at `center`?
bool triangleTouchesBox(vec3 center, float h, vec3 a, vec3 b, vec3 c)
{
    vec3 v0 = a - center, v1 = b - center, v2 = c - center;
    vec3 lo = min(v0, min(v1, v2)), hi = max(v0, max(v1, v2));
    if (any(greaterThan(lo, vec3(h))) || any(lessThan(hi, vec3(-h))))
        return false;
    vec3 e0 = v1 - v0, e1 = v2 - v1, e2 = v0 - v2;
    vec3 n = cross(e0, -e2);
    float r = h * (abs(n.x) + abs(n.y) + abs(n.z));
    if (abs(dot(n, v0)) > r)
        return false;
    for (int i = 0; i < 3; ++i) {
        vec3 unit = vec3(i == 0 ? 1.0 : 0.0, i == 1 ? 1.0 : 0.0, i == 2 ? 1.0 : 0.0);
        if (axisSeparates(cross(unit, e0), v0, v1, v2, h)) return false;
        if (axisSeparates(cross(unit, e1), v0, v1, v2, h)) return false;
        if (axisSeparates(cross(unit, e2), v0, v1, v2, h)) return false;
    }
    return true;
}

// Seeds of a face with unit normal n: max(0, n . s_o) / sqrt(3), or |n . s_o| / sqrt(3)
// when AO_TWO_SIDED (aogpu/reference/voxelize.py: octant_seeds).
void octantSeeds(vec3 n, out float seeds[8])
{
    for (int o = 0; o < 8; ++o) {
        float d = dot(n, aoOctantSign(o)) * 0.57735026918962576;  // 1 / sqrt(3)
#if AO_TWO_SIDED
        seeds[o] = clamp(abs(d), 0.0, 1.0);
#else
        seeds[o] = clamp(d, 0.0, 1.0);
#endif
    }
}

float depthOf(vec3 p, int axis) { return axis == 0 ? p.x : (axis == 1 ? p.y : p.z); }

// Whether the triangle lies strictly inside one cell of the grid (no corner on a cell face),
// and which: then the exact closed test meets that cell and no other, so a pass can handle it
// without walking its (triangle, column) pairs. Most triangles of a mesh finer than the grid.
bool insideOneCell(vec3 a, vec3 b, vec3 c, out ivec3 cell)
{
    vec3 lo = min(a, min(b, c)), hi = max(a, max(b, c));
    vec3 corner = floor(lo);
    cell = ivec3(corner);
    return all(equal(corner, floor(hi))) && all(greaterThan(lo, corner))
        && all(greaterThanEqual(corner, vec3(0.0))) && all(lessThan(corner, vec3(u_res)));
}

// The cells [k0, k1] along `axis` of column `pix` (in the projection plane of `axis`) that
// the triangle's plane can reach over the column's closed square. One extra cell each side
// absorbs float rounding; callers run the exact test on each.
void columnDepthRange(ivec2 pix, int axis, vec3 a, vec3 b, vec3 c, out int k0, out int k1)
{
    int depthRes = int(depthOf(vec3(u_res), axis));
    vec3 n = cross(b - a, c - a);
    vec2 nuv = projectToPlane(n, axis);
    float nw = depthOf(n, axis);
    vec2 auv = projectToPlane(a, axis);
    float aw = depthOf(a, axis);
    float wlo = -1e30, whi = 1e30;
    if (nw != 0.0) {  // zero only for a triangle that collapsed in float32: test its whole range
        wlo = 1e30;
        whi = -1e30;
        for (int i = 0; i < 4; ++i) {
            vec2 q = vec2(pix) + vec2(float(i & 1), float(i >> 1));
            float w = aw - dot(nuv, q - auv) / nw;
            wlo = min(wlo, w);
            whi = max(whi, w);
        }
    }
    wlo = max(wlo, min(depthOf(a, axis), min(depthOf(b, axis), depthOf(c, axis))));
    whi = min(whi, max(depthOf(a, axis), max(depthOf(b, axis), depthOf(c, axis))));
    k0 = max(int(ceil(wlo)) - 2, 0);
    k1 = min(int(floor(whi)) + 1, depthRes - 1);
}

#ifdef AO_VOXELIZE_WRITES
#include "bake/octant_texels.glsl"
layout(std430, binding = 0) buffer Seeds { uint seeds[]; };      // octant texel order, float bits
layout(std430, binding = 1) buffer Covered { uint covered[]; };  // [z][y][x], 0 or 1

// Test every cell of column `pix` that the triangle's plane can reach and record coverage
// and seeds with atomic max. Seeds are non-negative floats, so their bit patterns order like
// the values and atomicMax on uint is exact.
void voxelizeColumn(ivec2 pix, int axis, vec3 a, vec3 b, vec3 c, float faceSeeds[8])
{
    int k0, k1;
    columnDepthRange(pix, axis, a, b, c, k0, k1);
    int stride = octantStride(u_res);
    for (int k = k0; k <= k1; ++k) {
        ivec3 cell = cellFromPlane(pix, k, axis);
        if (!triangleTouchesBox(vec3(cell) + 0.5, 0.5, a, b, c))
            continue;
        int idx = (cell.z * u_res.y + cell.y) * u_res.x + cell.x;
        covered[idx] = 1u;
        int first = octantIndex(cell, u_res);
        for (int o = 0; o < 8; ++o) {
            if (faceSeeds[o] > 0.0)
                atomicMax(seeds[first + o * stride], floatBitsToUint(faceSeeds[o]));
        }
    }
}
#endif
