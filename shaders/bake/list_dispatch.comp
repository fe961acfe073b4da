#version 430
// An indirect dispatch over a list a GPU pass has built, without reading its length back:
// the list's count is the first uint of the buffer at LIST_BINDING. Work groups of 64 entries
// on x and y (each at most 65535, as aogpu.gl.dispatch.dispatch_2d splits them), u_z_groups
// on z; the dispatched shader flattens x and y and skips entries past the count. Used by
// aogpu.gl.dispatch.indirect_args (the solid-angle sources and clip lists, the distance
// seeds' list of triangles to walk).
layout(local_size_x = 1) in;

layout(std430, binding = LIST_BINDING) readonly buffer List { uint count; };
layout(std430, binding = ARGS_BINDING) writeonly buffer Args { uvec4 args; };

uniform uint u_z_groups;

#define MAX_GROUPS_PER_AXIS 65535u

void main()
{
    uint groups = (count + 63u) / 64u;
    uint x = min(groups, MAX_GROUPS_PER_AXIS);
    uint y = x == 0u ? 0u : (groups + x - 1u) / x;
    args = uvec4(x, y, x == 0u ? 0u : u_z_groups, 0u);
}
