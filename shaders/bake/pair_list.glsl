// A list of the columns layout's (triangle, grid column) pairs, built on the GPU: a pass over
// triangles appends the pairs of those it does not handle at once, and a pass over the list
// (an indirect dispatch, aogpu.gl.dispatch.indirect_args) walks them, with no search for a
// pair's triangle. Include after voxelize_common.glsl and the Triangles and PairStart
// buffers (voxelize_columns.comp's layout), with PAIR_LIST_BINDING defined; the host side is
// aogpu.voxelize.pair_list.
layout(std430, binding = PAIR_LIST_BINDING) buffer PairList { uint n_listed; uint pad_[3]; uvec2 listed[]; };

// Append all of triangle tri's pairs, as (pair, triangle).
void listPairs(uint tri)
{
    uint first = pairStart[tri], count = pairStart[tri + 1u] - first;
    uint at = atomicAdd(n_listed, count);
    for (uint i = 0u; i < count; ++i)
        listed[at + i] = uvec2(first + i, tri);
}

// This invocation's listed pair (groups of 64 flattened over x and y), if there is one: its
// triangle's index and record, and its column in the triangle's projection plane.
bool listedPair(out int tri, out Triangle t, out ivec2 pix)
{
    uint entry = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * 64u + gl_LocalInvocationIndex;
    if (entry >= n_listed)
        return false;
    uvec2 e = listed[entry];
    tri = int(e.y);
    t = tris[tri];
    int local = int(e.x - pairStart[tri]);
    int cols = int(t.n.w);
    pix = ivec2(int(t.b.w) + local % cols, int(t.c.w) + local / cols);
    return true;
}
