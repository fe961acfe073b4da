#version 430
// Per cell: W = mean of the 8 swept values; D = sum of v_o * (-s_o) points toward the
// occluders. Stores the directed solid angle (D_hat * W, W). Mirrors aogpu.reference.encode.
// Into the volume texture, or (AO_ENCODE_TO_BUFFER: a bake that only reads the volume back)
// into a buffer in the texture's texel order, with the same arithmetic.
#include "lib/conventions.glsl"
#include "bake/octant_texels.glsl"

layout(local_size_x = 64) in;
layout(r32f, binding = 1) readonly uniform image3D u_swept;  // octant texels
#ifndef AO_ENCODE_TO_BUFFER
#define AO_ENCODE_TO_BUFFER 0  // GLSL has no implicit 0 for an undefined macro
#endif
#if AO_ENCODE_TO_BUFFER
layout(std430, binding = 2) writeonly buffer Texels { vec4 texels[]; };  // [z][y][x], the texture's order
#else
layout(rgba32f, binding = 0) writeonly uniform image3D u_volume;
#endif

uniform ivec3 u_res;

void main()
{
    int nCells = u_res.x * u_res.y * u_res.z;
    // Work groups are laid out 2D: one row holds at most 65535 of them (GL's guaranteed
    // GL_MAX_COMPUTE_WORK_GROUP_COUNT), fewer than a 256^3 grid needs.
    int cell = int(gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x);
    if (cell >= nCells)
        return;
    ivec3 cell3 = ivec3(cell % u_res.x, (cell / u_res.x) % u_res.y, cell / (u_res.x * u_res.y));
    float v[8];
    float total = 0.0;
    for (int o = 0; o < 8; ++o) {
        v[o] = imageLoad(u_swept, octantTexel(o, cell3)).x;
        total += v[o];
    }
    // D_axis = sum of v over octants with s_axis = -1 minus those with s_axis = +1, taken as
    // differences of opposite pairs first. Inside solids the 8 values are nearly equal; each
    // difference is then exact (Sterbenz), so D keeps its relative precision where it is
    // small. Summing v_o * -s_o directly left rounding of order ulp(1) in D, which the
    // division by max(|D|, AO_DIRECTION_EPSILON) below amplified up to 1e4-fold (measured:
    // 8e-4 error in xyz for a nearly solid cell).
    vec3 d;
    for (int axis = 0; axis < 3; ++axis) {
        int bit = 1 << axis;
        float sum = 0.0;
        for (int o = 0; o < 8; ++o) {
            if ((o & bit) == 0)
                sum += v[o] - v[o | bit];
        }
        d[axis] = sum;
    }
    float w = total * 0.125;
    float len = length(d);
    vec3 xyz = d * (w / max(len, AO_DIRECTION_EPSILON));
#if AO_ENCODE_TO_BUFFER
    texels[cell] = vec4(xyz, w);
#else
    imageStore(u_volume, cell3, vec4(xyz, w));
#endif
}
