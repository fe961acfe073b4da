#version 410 core
// aogpu viewer: what the volume stores, on the slice plane, as display colours.
//
// Defines:
//   SLICE_MODE  0  W (fraction of the sphere occluded): white at 0 to dark blue at 0.5 and above
//               1  direction toward the occluders: rgb = 0.5 + 0.5 * D_hat, faded to white as W -> 0
//               2  one octant's swept value (u_octant, R32F), same ramp as W
// The texel layout is the library's (RGBA = D_hat * W, W); see shaders/lib/ao_volume.glsl.

#ifndef SLICE_MODE
#define SLICE_MODE 0
#endif

in vec3 v_uvw;

uniform sampler3D u_volume;     // RGBA32F (D_hat * W, W)
uniform sampler3D u_octant;     // R32F swept value of one octant (SLICE_MODE 2)

out vec4 out_color;

vec3 ramp(float w)
{
    // White to dark blue over [0, 0.5]: the range where the field changes most.
    float t = clamp(w * 2.0, 0.0, 1.0);
    return mix(vec3(1.0), vec3(0.05, 0.12, 0.45), t);
}

void main()
{
#if SLICE_MODE == 2
    vec3 c = ramp(texture(u_octant, v_uvw).r);
#else
    vec4 texel = texture(u_volume, v_uvw);
#if SLICE_MODE == 1
    float w = texel.w;
    vec3 d = w > 1e-6 ? texel.xyz / w : vec3(0.0);
    vec3 c = mix(vec3(1.0), 0.5 + 0.5 * d, clamp(w * 4.0, 0.0, 1.0));
#else
    vec3 c = ramp(texel.w);
#endif
#endif
    // Thin darker lines on the box edge so the slice's extent reads against the ground.
    vec3 edge = min(v_uvw, 1.0 - v_uvw);
    float border = step(min(min(edge.x, edge.y), edge.z), 0.004);
    out_color = vec4(mix(c, vec3(0.15), border), 1.0);
}
