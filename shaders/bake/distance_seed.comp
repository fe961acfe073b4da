#version 430
// Distance field, pass 1: every occupied cell records the triangle nearest its centre among
// those meeting it, over the same cells as voxelize_columns.comp (same upload, same column
// walk, same exact closed test), so the occupied cells are the voxeliser's.
// DISTANCE_SEED_PASS 0 takes the atomic minimum of the distance (non-negative float bits order
// like the values); pass 1, run after it, the smallest triangle index among those at exactly
// that distance. Each pass runs two ways:
//   DISTANCE_SEED_WALK 0, one invocation per triangle: a triangle strictly inside one cell
//     (insideOneCell) meets that cell alone and is handled at once; in pass 0 every other
//     triangle's (triangle, grid column) pairs are appended to a list;
//   DISTANCE_SEED_WALK 1, one invocation per listed pair: the column walk.
// So only the triangles that cross a cell face pay for the walk, and none for a search of
// the pair's triangle.
#include "bake/voxelize_common.glsl"
#include "bake/distance_common.glsl"

#ifndef DISTANCE_SEED_PASS
#define DISTANCE_SEED_PASS 0
#endif
#ifndef DISTANCE_SEED_WALK
#define DISTANCE_SEED_WALK 1
#endif

layout(local_size_x = 64) in;

layout(std430, binding = 2) readonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
layout(std430, binding = 4) buffer SeedDistance { uint seedDistance[]; };      // per cell, float bits
layout(std430, binding = 5) buffer SeedTriangle { uint seedTriangle[]; };      // per cell
#define PAIR_LIST_BINDING 7
#include "bake/pair_list.glsl"

uniform int u_triangles;

// Cell `cell` meets triangle `tri` (metric corners m): pass 0 its distance, pass 1 its index.
void seedCell(ivec3 cell, uint tri, MetricTriangle m)
{
    int idx = indexOfCell(cell, u_res);
    float d = pointTriangleDistance((vec3(cell) + 0.5) * u_metric, m.a.xyz, m.b.xyz, m.c.xyz);
#if DISTANCE_SEED_PASS == 0
    atomicMin(seedDistance[idx], floatBitsToUint(d));
#else
    if (floatBitsToUint(d) == seedDistance[idx])
        atomicMin(seedTriangle[idx], tri);
#endif
}

#if DISTANCE_SEED_WALK == 0
void main()
{
    uint tri = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (tri >= uint(u_triangles))
        return;
    Triangle t = tris[tri];
    ivec3 cell;
    if (insideOneCell(t.a.xyz, t.b.xyz, t.c.xyz, cell)) {
        seedCell(cell, tri, metricTriangle(tri));
        return;
    }
#if DISTANCE_SEED_PASS == 0
    listPairs(tri);
#endif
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
    MetricTriangle m = metricTriangle(uint(lo));
    int k0, k1;
    columnDepthRange(pix, axis, t.a.xyz, t.b.xyz, t.c.xyz, k0, k1);
    for (int k = k0; k <= k1; ++k) {
        ivec3 cell = cellFromPlane(pix, k, axis);
        if (triangleTouchesBox(vec3(cell) + 0.5, 0.5, t.a.xyz, t.b.xyz, t.c.xyz))
            seedCell(cell, uint(lo), m);
    }
}
#endif
