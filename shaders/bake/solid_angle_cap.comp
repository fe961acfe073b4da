#version 430
// Solid-angle propagation, "visibility-finer" composition: before a zone is scattered, the
// zones before it at each receiver of one grid, and the cap they cover. The nearer zones'
// total on this grid is its own sums (Parts, the fixed-point sums the scatters add to) and,
// above the volume's grid, the mean of the existing children of the finer grid's total
// (SA_FINER; the volume's grid has no total but its sums). Above the volume's grid it writes
// that total (F 0-3, F 4-7, and (D, the sum of B)) for the next grid up,
// and the cap: centred on D, its solid angle between the front-facing solid angle and the
// uniform cap of D's mean resultant (u_full_cap_weight), its fullness the front-facing solid
// angle over the cap's, stored as (fullness * D_hat, cos of its edge) for
// solid_angle_scatter.comp. Mirrors aogpu.reference.propagate_visibility (nearer_on and
// visibility).
#include "lib/conventions.glsl"
#include "bake/solid_angle_part.glsl"

#include "bake/cell_group.glsl"

#ifndef SA_FINER
#define SA_FINER 0   // 0: the volume's grid, 1: the grid above it (its finer sums: Fine), 2: higher
#endif
#ifndef SA_REACH_BLOCK
#define SA_REACH_BLOCK 4   // aogpu.solid_angle.REACH_BLOCK, which the stage always passes
#endif

layout(std430, binding = 0) readonly buffer Parts { uvec4 parts[]; };  // [receiver][SA_PART_UVEC4S]
layout(std430, binding = 1) readonly buffer Fine { uvec4 fine[]; };    // SA_FINER 1: the volume grid's sums
// SA_REACH: per block of the volume's grid, bit 1 where the scatters onto it may have reached
// (solid_angle_scatter.comp); elsewhere its sums are 0 and are not read.
#ifndef SA_REACH
#define SA_REACH 0
#endif
layout(std430, binding = 5) readonly buffer Reach { uint reach[]; };
uniform ivec3 u_reach_res;
uniform sampler3D u_finer[3];   // SA_FINER 2: the finer grid's total
layout(rgba32f, binding = 0) writeonly uniform image3D u_total[3];   // SA_FINER 1 and 2
layout(rgba32f, binding = 3) writeonly uniform image3D u_cap;

uniform ivec3 u_res;
uniform ivec3 u_finer_res;
uniform float u_inv_acc_scale;
uniform float u_full_cap_weight;   // aogpu.solid_angle.FULL_CAP_WEIGHT
#define SA_OCTANT_SR 1.5707963267948966
#define SA_PI 3.14159265358979

bool reached(ivec3 c)
{
#if SA_REACH
    ivec3 block = c / SA_REACH_BLOCK;
    return (reach[(block.z * u_reach_res.y + block.y) * u_reach_res.x + block.x] & 2u) != 0u;
#else
    return true;
#endif
}

void main()
{
    ivec3 r = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(r, u_res)))
        return;
    int cell = (r.z * u_res.y + r.y) * u_res.x + r.x;
#if SA_FINER == 0
    if (!reached(r)) {  // nothing nearer: nothing hidden
        imageStore(u_cap, r, vec4(0.0, 0.0, 0.0, -2.0));
        return;
    }
#endif
    Field own = SA_PART(parts, cell, u_inv_acc_scale);
    vec4 f0 = own.f0, f1 = own.f1;
    vec4 dw = vec4(own.d.xyz, dot(own.b0 + own.b1, vec4(1.0)));   // D, and the sum of B
#if SA_FINER
    vec4 s0 = vec4(0.0), s1 = vec4(0.0), s2 = vec4(0.0);
    float children = 0.0;
    for (int corner = 0; corner < 8; ++corner) {
        ivec3 c = 2 * r + ivec3(corner & 1, (corner >> 1) & 1, corner >> 2);
        if (any(greaterThanEqual(c, u_finer_res)))
            continue;
        children += 1.0;
#if SA_FINER == 1
        if (!reached(c))
            continue;
        Field child = SA_PART(fine, (c.z * u_finer_res.y + c.y) * u_finer_res.x + c.x, u_inv_acc_scale);
        s0 += child.f0;
        s1 += child.f1;
        s2 += vec4(child.d.xyz, dot(child.b0 + child.b1, vec4(1.0)));
#else
        s0 += texelFetch(u_finer[0], c, 0);
        s1 += texelFetch(u_finer[1], c, 0);
        s2 += texelFetch(u_finer[2], c, 0);
#endif
    }
    f0 += s0 / children;
    f1 += s1 / children;
    dw += s2 / children;
    imageStore(u_total[0], r, f0);
    imageStore(u_total[1], r, f1);
    imageStore(u_total[2], r, dw);
#endif
    float front = dot(min(f0, vec4(SA_OCTANT_SR)) + min(f1, vec4(SA_OCTANT_SR)), vec4(1.0));
    float weight = 0.5 * (dot(f0 + f1, vec4(1.0)) + dw.w);   // the sum of (F + B) / 2
    float len = length(dw.xyz);
    float resultant = clamp(len / max(weight, 1e-30), 0.0, 1.0);
    float solid = u_full_cap_weight * front
                  + (1.0 - u_full_cap_weight) * max(4.0 * SA_PI * (1.0 - resultant), front);
    float fullness = solid > 0.0 ? front / max(solid, 1e-30) : 0.0;
    float cosEdge = 1.0 - solid / (2.0 * SA_PI);
    // No net direction: the reference's cosine toward any source is 0, inside the cap where
    // its edge is at or past 90 degrees (every source hidden alike), else outside.
    vec4 cap = len > 0.0 ? vec4(fullness * dw.xyz / len, cosEdge)
                         : vec4(cosEdge <= 0.0 ? fullness : 0.0, 0.0, 0.0, -2.0);
    imageStore(u_cap, r, cap);
}
