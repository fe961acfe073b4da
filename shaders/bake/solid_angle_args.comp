#version 430
// Solid-angle propagation: the indirect dispatch of one level's scatter from the length of
// its list of sources (solid_angle_pool.comp): work groups of 64 sources on x and y (each at
// most 65535, as aogpu.gl.dispatch.dispatch_2d splits them), chunks of receiver offsets on z.
layout(local_size_x = 1) in;

layout(std430, binding = 3) readonly buffer Sources { uint n_sources; uint sources[]; };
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
