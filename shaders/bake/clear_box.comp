#version 430
// Zero the seeds and coverage of the cells in an inclusive box, before the triangles that
// can touch it are voxelised again (incremental re-bake, aogpu/incremental.py).
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
#include "bake/octant_texels.glsl"
layout(std430, binding = 0) buffer Seeds { uint seeds[]; };      // octant texel order
layout(std430, binding = 1) buffer Covered { uint covered[]; };  // [z][y][x]

uniform ivec3 u_res;
uniform ivec3 u_box_lo;
uniform ivec3 u_box_hi;

void main()
{
    ivec3 cell = u_box_lo + ivec3(gl_GlobalInvocationID);
    if (any(greaterThan(cell, u_box_hi)))
        return;
    int idx = (cell.z * u_res.y + cell.y) * u_res.x + cell.x;
    covered[idx] = 0u;
    int first = octantIndex(cell, u_res), stride = octantStride(u_res);
    for (int o = 0; o < 8; ++o)
        seeds[first + o * stride] = 0u;
}
