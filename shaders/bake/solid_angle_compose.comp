#version 430
// Solid-angle propagation: one level's fixed-point sums at each receiver (the scatter's, in
// solid_angle_scatter.comp), with the coarser levels' result, upsampled trilinearly from the
// grid one level up (SA_ACC 1), composed under them: per octant F and B as independent
// occluders, D added. With SA_LEVEL0 the level is level 1 and level 0's sums (same grid) are
// composed over that in the same pass, which then writes the volume texel
// (D_hat * W, W), W = sum over octants of min(max(F, B), pi/2) / 4pi (SA_ENCODE); else the
// 5 textures (F0-3, F4-7, B0-3, B4-7, D). Mirrors aogpu.reference.propagate.compose, upsample
// and encode.
#include "lib/conventions.glsl"
#include "bake/solid_angle_part.glsl"
#ifndef SA_REACH_BLOCK
#define SA_REACH_BLOCK 4   // aogpu.solid_angle.REACH_BLOCK, which the stage always passes
#endif

#include "bake/cell_group.glsl"

#ifndef SA_ACC
#define SA_ACC 0
#endif
#ifndef SA_ENCODE
#define SA_ENCODE 0
#endif
#ifndef SA_LEVEL0
#define SA_LEVEL0 0
#endif

// SolidAnglePart's words as uvec4 (solid_angle_part.glsl), [receiver][SA_PART_UVEC4S]
layout(std430, binding = 0) readonly buffer Parts { uvec4 parts[]; };
layout(std430, binding = 4) readonly buffer Level0 { uvec4 level0[]; };  // SA_LEVEL0
// With SA_REACH, the blocks the scatters of this pass's levels reached (bit 1: the level's
// sums in Parts, bit 0: level 0's), solid_angle_scatter.comp: elsewhere their sums are all 0,
// so they are not read. Most of a volume lies beyond every source's reach at levels 0 and 1
// (at 64^3, 75-82% of the shared meshes' cells are over 8 cells from any surface).
#ifndef SA_REACH
#define SA_REACH 0
#endif
layout(std430, binding = 5) readonly buffer Reach { uint reach[]; };
uniform ivec3 u_reach_res;
// The coarser result and this pass's: F0-3, F4-7, B0-3, B4-7, D, a 3D texture each. Sampled,
// not storage buffers: llvmpipe's buffer loads made the upsampling 2.5x slower.
uniform sampler3D u_coarse[5];
#if SA_ENCODE
layout(rgba32f, binding = 0) writeonly uniform image3D u_volume;
#else
layout(rgba32f, binding = 0) writeonly uniform image3D u_result[5];
#endif

uniform ivec3 u_rec_res;
uniform ivec3 u_acc_res;
uniform float u_inv_acc_scale;
#define SA_OCTANT_SR 1.5707963267948966

// The coarser result, upsampled trilinearly and clamped at the edges, two ways (the stage
// picks, aogpu.propagate.sampled_upsampling): SA_SAMPLED 1, by the sampler (LINEAR and
// CLAMP_TO_EDGE fields), 1.5x faster on llvmpipe, whose filter weighs in fp32 (within 7e-6
// of the fetches); SA_SAMPLED 0, 8 texel fetches and the weights written out, exact where a
// GPU's filter keeps 8-bit fractions of a coordinate fp32 cannot hold exactly.
#ifndef SA_SAMPLED
#define SA_SAMPLED 0
#endif
#if SA_SAMPLED
Field resultAt(vec3 uvw)
{
    return Field(textureLod(u_coarse[0], uvw, 0.0), textureLod(u_coarse[1], uvw, 0.0),
                 textureLod(u_coarse[2], uvw, 0.0), textureLod(u_coarse[3], uvw, 0.0),
                 textureLod(u_coarse[4], uvw, 0.0));
}
#else
Field resultAt(ivec3 c)
{
    c = clamp(c, ivec3(0), u_acc_res - 1);
    return Field(texelFetch(u_coarse[0], c, 0), texelFetch(u_coarse[1], c, 0), texelFetch(u_coarse[2], c, 0),
                 texelFetch(u_coarse[3], c, 0), texelFetch(u_coarse[4], c, 0));
}

void addScaled(inout Field sum, Field x, float wt)
{
    sum.f0 += wt * x.f0;
    sum.f1 += wt * x.f1;
    sum.b0 += wt * x.b0;
    sum.b1 += wt * x.b1;
    sum.d += wt * x.d;
}
#endif

#ifndef SA_SUM
#define SA_SUM 0
#endif
#if SA_SUM
// The "visibility-finer" composition: what a nearer zone hides is already out of the sums
// (solid_angle_scatter.comp), so the receiver grids' sums add.
Field composed(Field part, Field coarse)
{
    return Field(part.f0 + coarse.f0, part.f1 + coarse.f1, part.b0 + coarse.b0, part.b1 + coarse.b1,
                 part.d + coarse.d);
}
#else
// Per octant, a and c as fractions of the octant's solid angle, independent occluders.
vec4 union_(vec4 a, vec4 c)
{
    return (1.0 - (1.0 - min(a / SA_OCTANT_SR, 1.0)) * (1.0 - min(c / SA_OCTANT_SR, 1.0))) * SA_OCTANT_SR;
}

Field composed(Field part, Field coarse)
{
    return Field(union_(part.f0, coarse.f0), union_(part.f1, coarse.f1),
                 union_(part.b0, coarse.b0), union_(part.b1, coarse.b1), part.d + coarse.d);
}
#endif

void main()
{
    ivec3 r = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(r, u_rec_res)))
        return;
    int cell = (r.z * u_rec_res.y + r.y) * u_rec_res.x + r.x;
    const Field none = Field(vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));
#if SA_REACH
    ivec3 block = r / SA_REACH_BLOCK;
    uint reached = reach[(block.z * u_reach_res.y + block.y) * u_reach_res.x + block.x];
#else
    uint reached = 3u;
#endif
    Field part = (reached & 2u) != 0u ? SA_PART(parts, cell, u_inv_acc_scale) : none;
#if SA_ACC == 1
    // Cell-centred trilinear upsampling by 2, clamped at the edges (reference: upsample): the
    // receiver's centre, (r + 0.5) / 2 coarse cells from the coarse grid's low corner.
#if SA_SAMPLED
    part = composed(part, resultAt((vec3(r) + 0.5) / vec3(2 * u_acc_res)));
#else
    Field coarse = Field(vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));
    vec3 fr = (vec3(r) + 0.5) * 0.5 - 0.5;
    ivec3 i0 = ivec3(floor(fr));
    vec3 t = fr - vec3(i0);
    for (int corner = 0; corner < 8; ++corner) {
        ivec3 s = ivec3(corner & 1, (corner >> 1) & 1, corner >> 2);
        vec3 wt = mix(1.0 - t, t, vec3(s));
        addScaled(coarse, resultAt(i0 + s), wt.x * wt.y * wt.z);
    }
    part = composed(part, coarse);
#endif
#endif
#if SA_LEVEL0
    part = composed((reached & 1u) != 0u ? SA_PART(level0, cell, u_inv_acc_scale) : none, part);
#endif
#if SA_ENCODE
    vec4 v0 = min(max(part.f0, part.b0), SA_OCTANT_SR);
    vec4 v1 = min(max(part.f1, part.b1), SA_OCTANT_SR);
    float W = clamp(dot(v0 + v1, vec4(1.0)) / (4.0 * 3.14159265358979), 0.0, 1.0);
    float len = length(part.d.xyz);
    imageStore(u_volume, r, vec4(part.d.xyz * (W / max(len, AO_DIRECTION_EPSILON)), W));
#else
    imageStore(u_result[0], r, part.f0);
    imageStore(u_result[1], r, part.f1);
    imageStore(u_result[2], r, part.b0);
    imageStore(u_result[3], r, part.b1);
    imageStore(u_result[4], r, part.d);
#endif
}
