#version 430
// Conservative voxelisation without the rasteriser: one invocation per (triangle, grid
// column) pair, where the columns are those the triangle's closed box covers in its
// projection plane. Each invocation runs the same column walk and exact closed test as
// voxelize.frag. Pairs are laid out by an exclusive prefix sum over triangles (computed on
// the CPU with the candidate counts); a pair finds its triangle in a per-pair index
// (AO_PAIR_TRIANGLE; ~30% less voxelisation time than the search on llvmpipe, bunny 32^3)
// or, for very many pairs, by binary search in the prefix sum. Faster than the
// geometry-shader path on CPU devices, where per-primitive overhead dominates.
#define AO_VOXELIZE_WRITES
#include "bake/voxelize_common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 2) readonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
#ifndef AO_PAIR_TRIANGLE
#define AO_PAIR_TRIANGLE 0  // GLSL has no implicit 0 for an undefined macro
#endif
#if AO_PAIR_TRIANGLE
layout(std430, binding = 4) readonly buffer PairTriangle { uint pairTriangle[]; };  // per pair
#endif

uniform uint u_pairs;
uniform int u_triangles;

void main()
{
    uint pair = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (pair >= u_pairs)
        return;
#if AO_PAIR_TRIANGLE
    int lo = int(pairTriangle[pair]);
#else
    // Largest t with pairStart[t] <= pair.
    int lo = 0, hi = u_triangles - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) >> 1;
        if (pairStart[mid] <= pair) lo = mid; else hi = mid - 1;
    }
#endif
    Triangle t = tris[lo];
    int axis = int(t.a.w);
    int local = int(pair - pairStart[lo]);
    int cols = int(t.n.w);
    ivec2 pix = ivec2(int(t.b.w) + local % cols, int(t.c.w) + local / cols);

    float faceSeeds[8];
    octantSeeds(t.n.xyz, faceSeeds);
    voxelizeColumn(pix, axis, t.a.xyz, t.b.xyz, t.c.xyz, faceSeeds);
}
