#version 410 core
// aogpu's offscreen renderer: ambient light times the visibility left by every AO volume in
// the scene, plus one key light (Lambert, no shadow map). The AO code is exactly what an
// engine would write: include the library, call aoVolumeOcclusion per volume.
//
// Defines:
//   AO_VOLUMES      number of volumes bound (0: the plain shading pass, no AO code at all)
//   RENDER_OUTPUT   0 shaded colour (display-encoded, gamma 2.2)
//                   1 the AO term 1 - occlusion as grey (linear)
//                   2 data: (occlusion, world x, y, z) as floats, for tests
//                   3 the first bounce's irradiance (linear RGB), AO_BOUNCE only
//   AO_FORM_FACTOR  passed on to the library (exact or fast)
//   AO_BOUNCE       1: add each volume's first bounce (lib/ao_bounce.glsl) to the ambient light
//   DISTANCE_SHADOWS number of distance fields bound (0: the key light is unshadowed): the key
//                   light gets a soft shadow sphere-traced through lib/ao_distance.glsl

#include "lib/ao_volume.glsl"
#include "lib/ao_bounce.glsl"       // its functions are called only with AO_BOUNCE 1
#include "lib/ao_distance.glsl"
#ifndef AO_BOUNCE
#define AO_BOUNCE 0
#endif

#ifndef AO_VOLUMES
#define AO_VOLUMES 0
#endif
#ifndef RENDER_OUTPUT
#define RENDER_OUTPUT 0
#endif

in vec3 v_worldPos;
in vec3 v_worldNormal;

uniform vec3 u_albedo;
uniform vec3 u_ambient;         // sky light, linear RGB
uniform vec3 u_keyColor;        // key light, linear RGB
uniform vec3 u_keyDirection;    // unit, world space, pointing toward the light
uniform float u_aoStrength;     // 1: full AO term, 0: none

#if AO_VOLUMES > 0
uniform sampler3D u_volume[AO_VOLUMES];
uniform mat4 u_worldToVolume[AO_VOLUMES];
#if AO_BOUNCE
uniform vec3 u_volumeAlbedo[AO_VOLUMES];   // each volume's model reflectance, linear RGB
uniform vec3 u_up;                         // world up: the sky is the hemisphere above the ground
#endif
#endif

#ifndef DISTANCE_SHADOWS
#define DISTANCE_SHADOWS 0
#endif
#if DISTANCE_SHADOWS > 0
uniform sampler3D u_distance[DISTANCE_SHADOWS];
uniform mat4 u_distanceToVolume[DISTANCE_SHADOWS];
uniform float u_distanceScale[DISTANCE_SHADOWS];   // mesh -> world scale of each model
uniform float u_shadowStart;                       // world offset along the normal (about a cell)
uniform float u_shadowSoftness;                    // k of the penumbra: larger is harder

float sceneDistance(vec3 p)
{
    float d = 1e30;
    for (int i = 0; i < DISTANCE_SHADOWS; ++i)
        d = min(d, aoVolumeDistanceScaled(u_distance[i], u_distanceToVolume[i], p, u_distanceScale[i]));
    return d;
}

// Sphere-traced soft shadow toward the key light (Quilez's min(k d / t) penumbra): the
// visibility in [0, 1]. The field's value is a safe step: it never overestimates by more
// than the field's error (BENCHMARKS.md), and outside a box it is a lower bound.
float keyShadow(vec3 p, vec3 n, vec3 l)
{
    vec3 origin = p + n * u_shadowStart;
    float t = u_shadowStart, shade = 1.0;
    for (int step = 0; step < 64; ++step) {
        float d = sceneDistance(origin + l * t);
        shade = min(shade, u_shadowSoftness * d / t);
        if (shade < 0.001 || t > 1e3)
            break;
        t += max(d, 0.25 * u_shadowStart);
    }
    return clamp(shade, 0.0, 1.0);
}
#endif

out vec4 out_color;

void main()
{
    vec3 n = normalize(v_worldNormal);
    if (!gl_FrontFacing)
        n = -n;                 // one-sided leaves and open meshes: light the side we see

    // Volumes combine as independent occluders: visibilities multiply. With AO_BOUNCE, each
    // volume also gives back the light its model reflects (one bounce, summed over volumes),
    // from the same texture read.
    float visibility = 1.0;
    vec3 bounce = vec3(0.0);
#if AO_VOLUMES > 0
    for (int i = 0; i < AO_VOLUMES; ++i)
    {
#if AO_BOUNCE
        vec4 both = aoVolumeBounceOcclusion(u_volume[i], u_worldToVolume[i], v_worldPos, n, u_keyDirection,
                                            u_up, u_volumeAlbedo[i], u_keyColor, u_ambient);
        visibility *= 1.0 - both.w;
        bounce += both.rgb;
#else
        visibility *= 1.0 - aoVolumeOcclusion(u_volume[i], u_worldToVolume[i], v_worldPos, n);
#endif
    }
#endif
    float occlusion = 1.0 - visibility;

#if RENDER_OUTPUT == 2
    out_color = vec4(occlusion, v_worldPos);
#elif RENDER_OUTPUT == 1
    out_color = vec4(vec3(visibility), 1.0);
#elif RENDER_OUTPUT == 3
    out_color = vec4(bounce, 1.0);
#else
    vec3 ambient = u_ambient * (1.0 - u_aoStrength * occlusion) + u_aoStrength * bounce;
    vec3 key = u_keyColor * max(dot(n, u_keyDirection), 0.0);
#if DISTANCE_SHADOWS > 0
    if (dot(n, u_keyDirection) > 0.0)
        key *= keyShadow(v_worldPos, n, u_keyDirection);
#endif
    vec3 linear = u_albedo * (ambient + key);
    out_color = vec4(pow(max(linear, vec3(0.0)), vec3(1.0 / 2.2)), 1.0);
#endif
}
