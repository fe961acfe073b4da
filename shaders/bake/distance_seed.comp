#version 430
// Distance field, pass 1: every occupied cell records the triangle nearest its centre among
// those meeting it. One invocation per (triangle, grid column) pair, laid out exactly as for
// voxelize_columns.comp (same upload, same column walk, same exact closed test), so the
// occupied cells are the voxeliser's. DISTANCE_SEED_PASS 0 takes the atomic minimum of the
// distance (non-negative float bits order like the values); pass 1, run after it, the
// smallest triangle index among those at exactly that distance.
#include "bake/voxelize_common.glsl"
#include "bake/distance_common.glsl"

#ifndef DISTANCE_SEED_PASS
#define DISTANCE_SEED_PASS 0
#endif

layout(local_size_x = 64) in;

struct Triangle {
    vec4 a;      // xyz: corner in grid coordinates; w: projection axis (0, 1, 2)
    vec4 b;      // xyz: corner; w: first column u
    vec4 c;      // xyz: corner; w: first column v
    vec4 n;      // xyz: unit normal in mesh space; w: number of columns along u
};

layout(std430, binding = 2) readonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
layout(std430, binding = 4) buffer SeedDistance { uint seedDistance[]; };      // per cell, float bits
layout(std430, binding = 5) buffer SeedTriangle { uint seedTriangle[]; };      // per cell
layout(std430, binding = 8) readonly buffer MetricTriangles { MetricTriangle metricTris[]; };

uniform uint u_pairs;
uniform int u_triangles;

void main()
{
    uint pair = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (pair >= u_pairs)
        return;
    int lo = 0, hi = u_triangles - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) >> 1;
        if (pairStart[mid] <= pair) lo = mid; else hi = mid - 1;
    }
    Triangle t = tris[lo];
    int axis = int(t.a.w);
    int local = int(pair - pairStart[lo]);
    int cols = int(t.n.w);
    ivec2 pix = ivec2(int(t.b.w) + local % cols, int(t.c.w) + local / cols);
    MetricTriangle m = metricTris[lo];
    int k0, k1;
    columnDepthRange(pix, axis, t.a.xyz, t.b.xyz, t.c.xyz, k0, k1);
    for (int k = k0; k <= k1; ++k) {
        ivec3 cell = cellFromPlane(pix, k, axis);
        if (!triangleTouchesBox(vec3(cell) + 0.5, 0.5, t.a.xyz, t.b.xyz, t.c.xyz))
            continue;
        int idx = indexOfCell(cell, u_res);
        float d = pointTriangleDistance((vec3(cell) + 0.5) * u_metric, m.a.xyz, m.b.xyz, m.c.xyz);
#if DISTANCE_SEED_PASS == 0
        atomicMin(seedDistance[idx], floatBitsToUint(d));
#else
        if (floatBitsToUint(d) == seedDistance[idx])
            atomicMin(seedTriangle[idx], uint(lo));
#endif
    }
}
