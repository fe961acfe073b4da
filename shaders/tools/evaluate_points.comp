#version 430
// Evaluate the engine-facing AO functions at a list of inputs, so tests and benchmarks can
// compare the GLSL library with its numpy mirror (aogpu/evaluate.py).
//   EVAL_MODE 0: aoDirectedOcclusion(dsa[i], normal[i])
//   EVAL_MODE 1: aoVolumeOcclusionLocal(u_volume, position[i].xyz, normal[i])  (uvw space)
//   EVAL_MODE 2: aoVolumeOcclusion(u_volume, u_worldToVolume, position[i].xyz, normal[i])
//   EVAL_MODE 3: aoObjectNormal(u_worldToVolume, normal[i]), written as xyz of a vec4
//   EVAL_MODE 4: aoCapFormFactor(a.x, a.y)
//   EVAL_MODE 5: aoVolumeDistanceScaled(u_volume, u_worldToVolume, position[i].xyz, position[i].w)
#include "lib/ao_volume.glsl"
#include "lib/ao_distance.glsl"

#ifndef EVAL_MODE
#define EVAL_MODE 0
#endif

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Inputs { vec4 inputs[]; };   // per item: a, normal
#if EVAL_MODE == 3
layout(std430, binding = 1) writeonly buffer Outputs { vec4 outputs[]; };
#else
layout(std430, binding = 1) writeonly buffer Outputs { float outputs[]; };
#endif
uniform sampler3D u_volume;
uniform mat4 u_worldToVolume;
uniform int u_count;

void main()
{
    int i = int(gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x);
    if (i >= u_count)
        return;
    vec4 a = inputs[2 * i];
    vec3 n = inputs[2 * i + 1].xyz;
#if EVAL_MODE == 0
    outputs[i] = aoDirectedOcclusion(a, n);
#elif EVAL_MODE == 1
    outputs[i] = aoVolumeOcclusionLocal(u_volume, a.xyz, n);
#elif EVAL_MODE == 2
    outputs[i] = aoVolumeOcclusion(u_volume, u_worldToVolume, a.xyz, n);
#elif EVAL_MODE == 3
    outputs[i] = vec4(aoObjectNormal(u_worldToVolume, n), 0.0);
#elif EVAL_MODE == 5
    outputs[i] = aoVolumeDistanceScaled(u_volume, u_worldToVolume, a.xyz, a.w);
#else
    outputs[i] = aoCapFormFactor(a.x, a.y);
#endif
}
