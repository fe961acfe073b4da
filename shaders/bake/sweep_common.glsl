// Shared by the sweep layouts (sweep_rows.comp, sweep_planes.comp): images, indexing and
// the start box. In octant o's flipped frame (x' = x when s_o.x > 0, else nx-1-x, likewise
// y and z) every cell depends on its neighbours at x'-1, y'-1 and z'-1, so a cell whose
// upstream cone misses the box [u_occupied_lo, u_occupied_hi] keeps whatever the swept
// image holds: 0 in a cleared image when the box holds every seed (skipping empty space),
// or the previous bake's value when the box holds every changed seed (incremental re-bake).
// Only cells with x' >= first.x, y' >= first.y and z' >= first.z are computed; their
// neighbours are read from the image (0 outside the grid).
// Seeds and swept values are images, not storage buffers: on llvmpipe each storage-buffer
// access loops over the SIMD lanes, and the sweep ran 2-2.6x slower that way (aogpu/gl/octants.py).
#include "lib/conventions.glsl"
#include "bake/combine.glsl"
#include "bake/octant_texels.glsl"

layout(r32ui, binding = 0) readonly uniform uimage3D u_seeds;  // octant texels, float bits
layout(r32f, binding = 1) coherent uniform image3D u_swept;    // octant texels

uniform ivec3 u_res;           // (nx, ny, nz)
#include "bake/sweep_frame.glsl"

float seedValue(int o, int x, int y, int z)
{
    return uintBitsToFloat(imageLoad(u_seeds, octantTexel(o, ivec3(x, y, z))).x);
}


// AO_EXCLUDE_SELF 1: Willmott's self-occlusion-free variant. A cell stores what its upstream
// neighbours show it, out = C(a', b', c') with a' = seed_a + (1 - seed_a) * out_a, leaving its
// own seed out; a' is rebuilt from the neighbour's stored out and its seed. 0: the image
// holds the swept value v = w + (1 - w) * C(a, b, c) itself.
#ifndef AO_EXCLUDE_SELF
#define AO_EXCLUDE_SELF 0
#endif

// The swept value v of a cell, whichever of v or out the image holds.
float sweptValue(int o, int x, int y, int z)
{
    ivec3 texel = octantTexel(o, ivec3(x, y, z));
#if AO_EXCLUDE_SELF
    float w = uintBitsToFloat(imageLoad(u_seeds, texel).x);
    return w + (1.0 - w) * imageLoad(u_swept, texel).x;
#else
    return imageLoad(u_swept, texel).x;
#endif
}

// Compute cell (x, y, z) of octant o from its seed w and its upstream swept values a, b, c;
// store v or out, and return v (the next cell along the row reads it).
float sweepCell(int o, int x, int y, int z, float w, float a, float b, float c)
{
    float seen = aoCombine(a, b, c);
    float v = w + (1.0 - w) * seen;
    imageStore(u_swept, octantTexel(o, ivec3(x, y, z)), vec4(AO_EXCLUDE_SELF != 0 ? seen : v));
    return v;
}
