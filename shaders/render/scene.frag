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

#include "lib/ao_volume.glsl"
#include "lib/ao_bounce.glsl"       // its functions are called only with AO_BOUNCE 1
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
    vec3 linear = u_albedo * (ambient + key);
    out_color = vec4(pow(max(linear, vec3(0.0)), vec3(1.0 / 2.2)), 1.0);
#endif
}
