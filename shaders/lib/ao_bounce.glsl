// aogpu: the first bounce of light off a model, from its directional-occlusion volume.
//
// Includes lib/ao_volume.glsl (resolved by the project's include loader; elsewhere paste that
// file first). The same dialects: GLSL 3.30 core, 4.x, ES 3.00 (declare precision highp float
// and sampler3D first). aogpu/evaluate.py mirrors every function here, and a test keeps the
// two within 1e-5.
//
// Entry point:
//   vec3 aoVolumeBounce(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal,
//                       vec3 lightDirection, vec3 worldUp, vec3 albedo, vec3 lightColor,
//                       vec3 skyColor)
// returns the irradiance the model reflects onto the receiver, in the units of lightColor and
// skyColor. Add it to the ambient term before the receiver's albedo multiplies it:
//   color = albedo * (skyColor * (1 - occlusion) + bounce + direct)
//
//   lightDirection  unit vector toward the key light, world space
//   worldUp         the sky's up (the sky is the hemisphere above the ground plane)
//   albedo          the model's diffuse reflectance, linear RGB (the volume's metadata `albedo`)
//   lightColor      E_sun: key-light irradiance on a surface facing it
//   skyColor        E_sky: sky irradiance on an open, upward-facing surface (the ambient term)
//
// Derivation. The receiver at p (normal n) sees the model in the set of directions O it
// occludes; each such ray w ends on a model point q with normal m (the side facing p). With
// Lambertian reflectance rho, q sends radiance L(q) = (rho / pi) E(q), E(q) its irradiance. So
//   E_bounce(p) = integral over O of L(q(w)) max(0, n.w) dw = rho * occ * <E(q)>,
// with occ = (1/pi) integral over O of max(0, n.w) dw, exactly the AO term the library returns,
// and <E(q)> the mean of E(q) over O weighted by the same cosine. Without the model's shadow
// on itself,
//   E(q) = E_sun max(0, m.l) + E_sky V(q) (1 + m.up) / 2,
// (1 + m.up) / 2 being the sky hemisphere above the ground plane seen by a surface of normal m,
// and V(q) the part of it the model itself leaves. The points p sees lie in the same pocket
// of the model as p, so V(q) ~ 1 - occ: the sky bounce then vanishes where the model
// encloses the receiver (occ = 1), as it must. The volume knows the direction D toward the
// occluders, so the side of the model facing the receiver has normals around v = -D. Two
// models of that side (AO_BOUNCE_LOBE):
//   AO_BOUNCE_LOBE_SPHERE (default): the visible half of a sphere: a ray from p meets a normal
//     m with density max(0, m.v) / pi (projected area), so
//       f = (1/pi) integral max(0, m.v) max(0, m.l) dm = 2 / (3 pi) (sin a + (pi - a) cos a),
//     a = angle(v, l): the phase law of a Lambertian sphere (2/3 facing the light, 2/(3 pi)
//     side-on, 0 from behind), and, since that density has mean normal (2/3) v,
//       g = (1 + (2/3) v.up) / 2;
//   AO_BOUNCE_LOBE_CLAMPED: one flat face of normal v: f = max(0, v.l), g = (1 + v.up) / 2.
// E_bounce = rho * occ * (E_sun * f + E_sky * g * (1 - occ)).
// Where trilinear filtering mixed directions (directionality |xyz| / w < 1) f and g are blended
// toward their means over all v, 1/4 for f (either lobe) and 1/2 for g, as the AO term blends
// its cap toward w. Left out (first order): the model's shadow on itself and the light the
// ground sends back up. Against Embree ground truth that has all of it (aogpu bench bounce,
// BENCHMARKS.md) the sphere lobe leaves less error than the flat face on the shared meshes.
#ifndef AOGPU_AO_BOUNCE_GLSL
#define AOGPU_AO_BOUNCE_GLSL

#include "lib/ao_volume.glsl"

#define AO_BOUNCE_LOBE_SPHERE 0
#define AO_BOUNCE_LOBE_CLAMPED 1
#ifndef AO_BOUNCE_LOBE
#define AO_BOUNCE_LOBE AO_BOUNCE_LOBE_SPHERE
#endif

// f: mean of max(0, m.l) over the visible side's normals m, from c = v.l (v the side's axis).
float aoBounceSunLobe(float c)
{
    c = clamp(c, -1.0, 1.0);
#if AO_BOUNCE_LOBE == AO_BOUNCE_LOBE_CLAMPED
    return max(c, 0.0);
#else
    float s = sqrt(max(1.0 - c * c, 0.0));
    float a = atan(s, c);                          // acos(c), written as atan like the library
    return (2.0 / (3.0 * AO_PI)) * (s + (AO_PI - a) * c);
#endif
}

// g: mean of (1 + m.up) / 2 over the visible side's normals, from c = v.up.
float aoBounceSkyLobe(float c)
{
    c = clamp(c, -1.0, 1.0);
#if AO_BOUNCE_LOBE == AO_BOUNCE_LOBE_CLAMPED
    return 0.5 + 0.5 * c;
#else
    return 0.5 + c / 3.0;
#endif
}

// (f, g) for one directed solid angle `dsa` = (xyz, w), light direction l and up, all in the
// same (object) space; l and up need not be unit length (zero gives a cosine of 0).
vec2 aoDirectedBounceLobes(vec4 dsa, vec3 l, vec3 up)
{
    float w = clamp(dsa.w, 0.0, 1.0);
    float len = length(dsa.xyz);
    if (w <= 0.0 || len <= 0.0)
        return vec2(0.25, 0.5);
    float directionality = min(len / w, 1.0);
    vec3 v = -dsa.xyz / len;                       // the model's side that faces the receiver
    float ll = length(l);
    float lu = length(up);
    float cl = ll > 0.0 ? dot(v, l) / ll : 0.0;
    float cu = lu > 0.0 ? dot(v, up) / lu : 0.0;
    return vec2(mix(0.25, aoBounceSunLobe(cl), directionality),
                mix(0.5, aoBounceSkyLobe(cu), directionality));
}

// The bounce and the AO term from one texture read: (bounce.rgb, occlusion), at volume
// coordinates uvw (0 outside [0, 1]^3; .w is exactly aoVolumeOcclusionLocal: the same fade and
// normal offset), with the normal, light and up in the volume's object space.
vec4 aoVolumeBounceOcclusionLocal(sampler3D volume, vec3 uvw, vec3 objectNormal, vec3 objectLight,
                                  vec3 objectUp, vec3 albedo, vec3 lightColor, vec3 skyColor)
{
    if (!(all(greaterThanEqual(uvw, vec3(0.0))) && all(lessThanEqual(uvw, vec3(1.0)))))
        return vec4(0.0);
    vec3 size = vec3(textureSize(volume, 0));
    float fade = aoBorderFade(uvw, size);
    if (fade <= 0.0)
        return vec4(0.0);
    vec4 dsa = texture(volume, uvw + aoNormalOffset(objectNormal, size));
    float occlusion = fade * aoDirectedOcclusion(dsa, objectNormal);
    vec2 lobes = aoDirectedBounceLobes(dsa, objectLight, objectUp);
    vec3 bounce = albedo * occlusion * (lightColor * lobes.x + skyColor * (lobes.y * (1.0 - occlusion)));
    return vec4(bounce, occlusion);
}

vec3 aoVolumeBounceLocal(sampler3D volume, vec3 uvw, vec3 objectNormal, vec3 objectLight,
                         vec3 objectUp, vec3 albedo, vec3 lightColor, vec3 skyColor)
{
    return aoVolumeBounceOcclusionLocal(volume, uvw, objectNormal, objectLight, objectUp, albedo,
                                        lightColor, skyColor).rgb;
}

// The engine entry point (see the top of this file). Directions go into object space by the
// same matrix as the normal (aoObjectNormal: R^T d for any cell shape).
vec3 aoVolumeBounce(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal,
                    vec3 lightDirection, vec3 worldUp, vec3 albedo, vec3 lightColor, vec3 skyColor)
{
    vec3 uvw = (worldToVolume * vec4(worldPos, 1.0)).xyz;
    return aoVolumeBounceOcclusionLocal(volume, uvw, aoObjectNormal(worldToVolume, worldNormal),
                                        aoObjectNormal(worldToVolume, lightDirection),
                                        aoObjectNormal(worldToVolume, worldUp), albedo, lightColor,
                                        skyColor).rgb;
}

// Both terms at once, (bounce.rgb, occlusion) with .w = aoVolumeOcclusion: a renderer that
// shades with AO and bounce reads the volume once per receiver.
vec4 aoVolumeBounceOcclusion(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal,
                             vec3 lightDirection, vec3 worldUp, vec3 albedo, vec3 lightColor,
                             vec3 skyColor)
{
    vec3 uvw = (worldToVolume * vec4(worldPos, 1.0)).xyz;
    return aoVolumeBounceOcclusionLocal(volume, uvw, aoObjectNormal(worldToVolume, worldNormal),
                                        aoObjectNormal(worldToVolume, lightDirection),
                                        aoObjectNormal(worldToVolume, worldUp), albedo, lightColor,
                                        skyColor);
}

#endif
