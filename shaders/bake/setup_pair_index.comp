#version 430
// Per (triangle, column) pair, its triangle: the largest t with pairStart[t] <= pair, by
// binary search over the prefix sum (one invocation per pair: no invocation loops long,
// whatever the size of a triangle). The per-pair index voxelize_columns.comp reads.
layout(local_size_x = 64) in;

layout(std430, binding = 3) readonly buffer PairStart { uint pairStart[]; };  // F + 1 entries
layout(std430, binding = 4) writeonly buffer PairTriangle { uint pairTriangle[]; };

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
    pairTriangle[pair] = uint(lo);
}
