#version 430
// Evaluate the first-bounce functions of lib/ao_bounce.glsl at a list of inputs, so tests can
// compare the GLSL with its numpy mirror (aogpu/evaluate.py).
//   EVAL_MODE 0: vec4(aoDirectedBounceLobes(dsa[i], u_light, u_up), 0, 0)
//   EVAL_MODE 1: aoVolumeBounceLocal(u_volume, position[i].xyz, normal[i], u_light, u_up, ...)
//   EVAL_MODE 2: aoVolumeBounce(u_volume, u_worldToVolume, position[i].xyz, normal[i], u_light, u_up, ...)
//   EVAL_MODE 3: aoVolumeBounceOcclusion(the same arguments): (bounce.rgb, occlusion)
#include "lib/ao_bounce.glsl"

#ifndef EVAL_MODE
#define EVAL_MODE 0
#endif

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Inputs { vec4 inputs[]; };   // per item: a, normal
layout(std430, binding = 1) writeonly buffer Outputs { vec4 outputs[]; };
uniform sampler3D u_volume;
uniform mat4 u_worldToVolume;
uniform vec3 u_light;
uniform vec3 u_up;
uniform vec3 u_albedo;
uniform vec3 u_lightColor;
uniform vec3 u_skyColor;
uniform int u_count;

void main()
{
    int i = int(gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x);
    if (i >= u_count)
        return;
    vec4 a = inputs[2 * i];
    vec3 n = inputs[2 * i + 1].xyz;
#if EVAL_MODE == 0
    outputs[i] = vec4(aoDirectedBounceLobes(a, u_light, u_up), 0.0, 0.0);
#elif EVAL_MODE == 1
    outputs[i] = vec4(aoVolumeBounceLocal(u_volume, a.xyz, n, u_light, u_up, u_albedo, u_lightColor, u_skyColor), 0.0);
#elif EVAL_MODE == 3
    outputs[i] = aoVolumeBounceOcclusion(u_volume, u_worldToVolume, a.xyz, n, u_light, u_up, u_albedo,
                                         u_lightColor, u_skyColor);
#else
    outputs[i] = vec4(aoVolumeBounce(u_volume, u_worldToVolume, a.xyz, n, u_light, u_up, u_albedo,
                                     u_lightColor, u_skyColor), 0.0);
#endif
}
