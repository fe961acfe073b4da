#version 430
// Distance field: the voxeliser's coverage (a storage buffer, one uint a cell) as an r8ui
// image, and the seed pass's triangle per cell as an r32ui image, for the passes that read
// several cells' worth of each: the propagation reads the coverage once per cell and octant,
// the resolve 8 cells' seed triangles a cell. On llvmpipe a storage-buffer load loops over the
// SIMD lanes and an image load does not, so one buffer load a cell here replaces eight.
#include "bake/cell_group.glsl"

layout(std430, binding = 0) readonly buffer Covered { uint covered[]; };             // [z][y][x]
layout(std430, binding = 5) readonly buffer SeedTriangle { uint seedTriangle[]; };   // [z][y][x]
layout(r8ui, binding = 2) writeonly uniform uimage3D u_occupied;
layout(r32ui, binding = 3) writeonly uniform uimage3D u_seed_triangles;

uniform ivec3 u_res;

void main()
{
    ivec3 p = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(p, u_res)))
        return;
    int cell = (p.z * u_res.y + p.y) * u_res.x + p.x;
    imageStore(u_occupied, p, uvec4(covered[cell] != 0u ? 1u : 0u));
    imageStore(u_seed_triangles, p, uvec4(seedTriangle[cell]));
}
