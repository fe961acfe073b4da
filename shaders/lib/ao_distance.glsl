// aogpu distance field: the engine-facing lookup. Self-contained (no includes); compiles
// unchanged as GLSL 3.30 core, 4.x and GLSL ES 3.00 (on ES declare `precision highp float;
// precision highp sampler3D;` first). Mirrored line by line by aogpu/evaluate.py
// (volume_distance); tests/test_distance.py and tests/test_dialects.py hold the two together.
//
//   field          3D texture nx x ny x nz, one channel (R16F or R32F; .r is read): texel
//                  (i, j, k) = the distance at the centre of cell (x, y, z) = vol.distance[k, j, i],
//                  in mesh units, negative inside a closed mesh (the file's metadata says
//                  whether the field is signed). GL_LINEAR, GL_CLAMP_TO_EDGE on all axes.
//   worldToVolume  world -> volume uvw in [0, 1]^3, the same matrix as aoVolumeOcclusion's:
//                  vol.world_to_volume(model), for a model that rotates, translates and
//                  scales uniformly.
//   meshToWorld    the model matrix's uniform scale (1.0 when the mesh is placed unscaled).
//                  The matrix alone can't give it: its rows hold box size times scale.
//
// Returns the distance in world units. Inside the box it is the trilinear field; outside,
// where nothing is stored, max(b, d - b) with b the distance to the box and d the field at
// the nearest box point: a lower bound on the true distance when the mesh lies inside the
// box (the bake's grown bounds), so sphere tracing through it never oversteps.
#ifndef AOGPU_AO_DISTANCE_GLSL
#define AOGPU_AO_DISTANCE_GLSL

float aoVolumeDistanceScaled(sampler3D field, mat4 worldToVolume, vec3 worldPos, float meshToWorld)
{
    vec3 uvw = (worldToVolume * vec4(worldPos, 1.0)).xyz;
    vec3 inside = clamp(uvw, 0.0, 1.0);
    float d = texture(field, inside).r * meshToWorld;
    // Row i of mat3(worldToVolume) has length 1 / (world size of the box along axis i).
    mat3 L = mat3(worldToVolume);
    vec3 rowLength = vec3(length(vec3(L[0][0], L[1][0], L[2][0])),
                          length(vec3(L[0][1], L[1][1], L[2][1])),
                          length(vec3(L[0][2], L[1][2], L[2][2])));
    float b = length((uvw - inside) / rowLength);
    return b > 0.0 ? max(b, d - b) : d;
}

// The same for a model placed without scale (mesh units are world units).
float aoVolumeDistance(sampler3D field, mat4 worldToVolume, vec3 worldPos)
{
    return aoVolumeDistanceScaled(field, worldToVolume, worldPos, 1.0);
}

#endif
