#version 430
// Solid-angle propagation: per octant of directions, the unshadowed solid angle of the
// surface facing each receiver cell centre (F) and facing away from it (B), from the sources
// of one pyramid level through a tap table, weighted by the level's distance band
// (aogpu/solid_angle.py); plus D, the solid-angle-weighted direction. Receivers are the
// cells of the same level (u_ratio 1) or of the level below (u_ratio 2). The coarser levels'
// result, upsampled trilinearly from the grid one level up (SA_ACC 1) or read at the same
// cell (SA_ACC 2), is composed under it: per octant F and B as independent occluders, D
// added. Writes the 5 vec4 (F0-3, F4-7, B0-3, B4-7, D) or, with SA_ENCODE, the volume texel
// (D_hat * W, W), W = sum over octants of min(max(F, B), pi/2) / 4pi.
// Mirrors aogpu.reference.propagate.level_sum, upsample, compose and encode.
#include "lib/conventions.glsl"

layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;

#ifndef SA_ACC
#define SA_ACC 0
#endif
#ifndef SA_ENCODE
#define SA_ENCODE 0
#endif
#ifndef SA_KIND
#define SA_KIND 0   // 0 first, 1 middle, 2 top: aogpu.solid_angle.band_weight
#endif

layout(std430, binding = 0) readonly buffer Sources { vec4 src[]; };   // [cell][3]
layout(std430, binding = 1) readonly buffer Taps { ivec4 taps[]; };
#ifndef SA_BLOCKS
#define SA_BLOCKS 0
#endif
layout(std430, binding = 4) readonly buffer Blocks { ivec4 blocks[]; };  // (offset, first tap)
layout(std430, binding = 5) readonly buffer Occupancy { vec4 occ[]; };  // the next level up
layout(std430, binding = 2) readonly buffer Acc { vec4 acc[]; };       // coarser result, [cell][5]
layout(std430, binding = 3) writeonly buffer Result { vec4 result[]; }; // [cell][5]
#if SA_ENCODE
layout(rgba32f, binding = 0) writeonly uniform image3D u_volume;
#endif

uniform ivec3 u_src_res;
uniform ivec3 u_rec_res;
uniform ivec3 u_acc_res;
uniform int u_ratio;
uniform int u_class_mod;
uniform int u_tap_start[9];
uniform int u_block_start[65];
uniform ivec3 u_occ_res;
uniform vec3 u_cell;     // source cell size, mesh units
uniform vec3 u_face0;    // level-0 face areas (yz, xz, xy)
uniform float u_near;
uniform float u_far;
uniform float u_reg;
#define SA_TIE 1e-3

float phi(float t)
{
    float x = clamp((u_far - t) / (u_far - u_near), 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

float bandWeight(float rho)
{
#if SA_KIND == 0
    return phi(rho);
#elif SA_KIND == 1
    return phi(rho) - phi(2.0 * rho);
#else
    return 1.0 - phi(2.0 * rho);
#endif
}

#define SA_OCTANT_SR 1.5707963267948966

void accAt(ivec3 c, float wt, inout vec4 sum[5])
{
    c = clamp(c, ivec3(0), u_acc_res - 1);
    int base = ((c.z * u_acc_res.y + c.y) * u_acc_res.x + c.x) * 5;
    for (int i = 0; i < 5; ++i)
        sum[i] += wt * acc[base + i];
}

// Add source cell j (empty: nothing) to the receiver at `centre` (in source cells).
void addSource(ivec3 j, vec3 centre, vec3 face, inout vec4 front[2], inout vec4 back[2], inout vec3 dir)
{
    if (any(lessThan(j, ivec3(0))) || any(greaterThanEqual(j, u_src_res)))
        return;
    int idx = ((j.z * u_src_res.y + j.y) * u_src_res.x + j.x) * 3;
    vec4 p = src[idx];
    if (p.w <= 0.0)
        return;
    vec4 n = src[idx + 1];
    vec3 at = src[idx + 2].xyz / p.w;
    vec3 offset = vec3(j) + at - centre;
    float weight = bandWeight(length(offset));
    vec3 w = offset * u_cell;
    float r2 = dot(w, w);
    vec3 q = vec3(r2) + u_reg * u_face0;
    vec3 k = face * w / (q * sqrt(q));
    float kd = dot(k, p.xyz - n.xyz);
    float km = dot(abs(k), min(p.xyz, n.xyz));
    float f = (max(0.0, -kd) + km) * weight;
    float b = (max(0.0, kd) + km) * weight;
    // The octant of the direction toward the source, as one-hot weights (no dynamically
    // indexed arrays: llvmpipe spills them). A source on an octant's boundary plane (within
    // SA_TIE cells: symmetric scenes put many there, and float rounding must not pick the
    // side) is shared equally by the octants that meet there: s = 0.5 on that axis.
    vec3 side = mix(step(0.0, w) - vec3(equal(w, vec3(0.0))), vec3(0.5), lessThan(abs(offset), vec3(SA_TIE)));
    vec4 xy = vec4((1.0 - side.x) * (1.0 - side.y), side.x * (1.0 - side.y),
                   (1.0 - side.x) * side.y, side.x * side.y);
    vec4 lo = xy * (1.0 - side.z), hi = xy * side.z;
    front[0] += f * lo;
    front[1] += f * hi;
    back[0] += b * lo;
    back[1] += b * hi;
    dir += w * (0.5 * (f + b) * inversesqrt(max(r2, 1e-30)));  // w = 0: k = 0, nothing
}

void main()
{
    // Receivers are scheduled by class, r mod u_class_mod on each axis (4 with blocks at
    // ratio 2, else 2), so one work group's invocations share parity and parent parity, and
    // with them the tap and block lists: on SIMD CPUs (llvmpipe) their loops stay in step.
    int classes = u_class_mod * u_class_mod * u_class_mod;
    int zGroups = int(gl_NumWorkGroups.z) / classes;
    int cls = int(gl_WorkGroupID.z) / zGroups;
    ivec3 h = ivec3(gl_WorkGroupID.xy, int(gl_WorkGroupID.z) % zGroups) * 4 + ivec3(gl_LocalInvocationID);
    ivec3 r = h * u_class_mod + ivec3(cls % u_class_mod, (cls / u_class_mod) % u_class_mod,
                                      cls / (u_class_mod * u_class_mod));
    if (any(greaterThanEqual(r, u_rec_res)))
        return;
    ivec3 parent = r / u_ratio;
    ivec3 par = r - parent * u_ratio;
    int parity = u_ratio == 2 ? par.x + 2 * par.y + 4 * par.z : 0;
    vec3 centre = (vec3(r) + 0.5) / float(u_ratio);
    vec3 face = vec3(u_cell.y * u_cell.z, u_cell.x * u_cell.z, u_cell.x * u_cell.y);
    vec4 front[2], back[2];  // octants 0-3 and 4-7 (bit 0 x, bit 1 y, bit 2 z)
    front[0] = front[1] = back[0] = back[1] = vec4(0.0);
    vec3 dir = vec3(0.0);
#if SA_BLOCKS
    // Taps grouped by the next level's cell that holds their sources: skip a group whose
    // cell is empty (aogpu.solid_angle.block_table).
    ivec3 grand = parent / 2;
    ivec3 q = parent - 2 * grand;
    int combo = parity + 8 * (q.x + 2 * q.y + 4 * q.z);
    for (int bi = u_block_start[combo]; bi + 1 < u_block_start[combo + 1]; ++bi) {
        ivec4 blk = blocks[bi];
        ivec3 g = grand + blk.xyz;
        if (any(lessThan(g, ivec3(0))) || any(greaterThanEqual(g, u_occ_res)))
            continue;
        if (occ[((g.z * u_occ_res.y + g.y) * u_occ_res.x + g.x) * 3].w <= 0.0)
            continue;
        int end = blocks[bi + 1].w;
        for (int i = blk.w; i < end; ++i)
            addSource(parent + taps[i].xyz, centre, face, front, back, dir);
    }
#else
    for (int i = u_tap_start[parity]; i < u_tap_start[parity + 1]; ++i)
        addSource(parent + taps[i].xyz, centre, face, front, back, dir);
#endif
    vec4 part[5];
    part[0] = front[0];
    part[1] = front[1];
    part[2] = back[0];
    part[3] = back[1];
    part[4] = vec4(dir, 0.0);
#if SA_ACC != 0
    vec4 coarse[5];
    for (int i = 0; i < 5; ++i)
        coarse[i] = vec4(0.0);
#if SA_ACC == 1
    // Cell-centred trilinear upsampling by 2, clamped at the edges (reference: upsample).
    vec3 fr = (vec3(r) + 0.5) * 0.5 - 0.5;
    ivec3 i0 = ivec3(floor(fr));
    vec3 t = fr - vec3(i0);
    for (int corner = 0; corner < 8; ++corner) {
        ivec3 s = ivec3(corner & 1, (corner >> 1) & 1, corner >> 2);
        vec3 wt = mix(1.0 - t, t, vec3(s));
        accAt(i0 + s, wt.x * wt.y * wt.z, coarse);
    }
#else
    accAt(r, 1.0, coarse);
#endif
    for (int i = 0; i < 4; ++i) {
        vec4 a = min(part[i] / SA_OCTANT_SR, 1.0);
        vec4 c = min(coarse[i] / SA_OCTANT_SR, 1.0);
        part[i] = (1.0 - (1.0 - a) * (1.0 - c)) * SA_OCTANT_SR;
    }
    part[4] += coarse[4];
#endif
#if SA_ENCODE
    vec4 v0 = min(max(part[0], part[2]), SA_OCTANT_SR);
    vec4 v1 = min(max(part[1], part[3]), SA_OCTANT_SR);
    float W = clamp(dot(v0 + v1, vec4(1.0)) / (4.0 * 3.14159265358979), 0.0, 1.0);
    float len = length(part[4].xyz);
    imageStore(u_volume, r, vec4(part[4].xyz * (W / max(len, AO_DIRECTION_EPSILON)), W));
#else
    int outBase = ((r.z * u_rec_res.y + r.y) * u_rec_res.x + r.x) * 5;
    for (int i = 0; i < 5; ++i)
        result[outBase + i] = part[i];
#endif
}
