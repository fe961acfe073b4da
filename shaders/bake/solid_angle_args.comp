#version 430
// Solid-angle propagation: an indirect dispatch from the length of a list, the first uint of
// the buffer at SA_COUNT_BINDING: a level's sources (solid_angle_pool.comp) for its scatter,
// or the pairs to clip (solid_angle_seeds.comp). Work groups of 64 entries on x and y (each
// at most 65535, as aogpu.gl.dispatch.dispatch_2d splits them), u_chunks on z.
layout(local_size_x = 1) in;

#ifndef SA_COUNT_BINDING
#define SA_COUNT_BINDING 3
#endif
layout(std430, binding = SA_COUNT_BINDING) readonly buffer List { uint n_sources; };
layout(std430, binding = 6) writeonly buffer Args { uvec4 args; };

uniform uint u_chunks;

#define MAX_GROUPS_PER_AXIS 65535u

void main()
{
    uint groups = (n_sources + 63u) / 64u;
    uint x = min(groups, MAX_GROUPS_PER_AXIS);
    uint y = x == 0u ? 0u : (groups + x - 1u) / x;
    args = uvec4(x, y, x == 0u ? 0u : u_chunks, 0u);
}
