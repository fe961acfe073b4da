// aogpu: evaluate a directional ambient-occlusion volume.
//
// Self-contained: include it after your #version line (GLSL 3.30+, 4.x, ES 3.00 with a
// default float precision). aogpu/evaluate.py is its numpy mirror, and a test keeps the
// two within 1e-5 of each other.
//
// Texture: a 3D RGBA float texture (RGBA32F or RGBA16F; RGBA8 after decoding xyz * 2 - 1),
// LINEAR filtering, CLAMP_TO_EDGE. Texel (i, j, k) is cell x = i, y = j, z = k. Each texel
// holds a directed solid angle (xyz, w): w in [0, 1] is the fraction of the sphere the
// occluders cover, xyz = w * (unit direction toward the occluders), so |xyz| <= w.
//
// Returned value: occlusion in [0, 1], the cosine-weighted fraction of the hemisphere around
// the normal that the occluders block. Shade with ambient * (1.0 - occlusion).
#ifndef AOGPU_AO_VOLUME_GLSL
#define AOGPU_AO_VOLUME_GLSL

#define AO_PI 3.14159265358979

// Form factor of a spherical cap of half-angle alpha (cosAlpha >= 0, i.e. at most a
// hemisphere) whose axis is at angle theta from the normal, clipped by the horizon:
// (1/pi) * integral over the cap of max(0, cos). Snyder 1996, as restated by Lagarde and
// de Rousiers 2014 for sphere lights below the horizon.
float aoSmallCapFormFactor(float cosTheta, float cosAlpha)
{
    float sin2Alpha = max(1.0 - cosAlpha * cosAlpha, 0.0);
    float sinAlpha = sqrt(sin2Alpha);
    if (cosTheta >= sinAlpha)
        return cosTheta * sin2Alpha;               // wholly above the horizon
    if (cosTheta <= -sinAlpha)
        return 0.0;                                // wholly below
    float sinTheta = sqrt(max(1.0 - cosTheta * cosTheta, 1e-12));
    float x = cosAlpha / sinAlpha;                 // cot(alpha); sinAlpha > |cosTheta| >= 0 here
    float y = clamp(-x * cosTheta / sinTheta, -1.0, 1.0);
    float sqrtY = sqrt(1.0 - y * y);
    float sinThetaSqrtY = sinTheta * sqrtY;
    // acos(y) written as atan(sqrt(1 - y^2), y): some drivers' acos is only good to ~1e-4.
    float ff = (cosTheta * atan(sqrtY, y) - x * sinThetaSqrtY) * sin2Alpha + atan(sinThetaSqrtY, x);
    return clamp(ff * (1.0 / AO_PI), 0.0, 1.0);
}

// Any cap: one larger than a hemisphere is the sphere minus the opposite small cap, and
// the whole sphere's form factor is 1.
float aoCapFormFactor(float cosTheta, float cosAlpha)
{
    if (cosAlpha >= 0.0)
        return aoSmallCapFormFactor(cosTheta, cosAlpha);
    return 1.0 - aoSmallCapFormFactor(-cosTheta, -cosAlpha);
}

// Occlusion of one directed solid angle `dsa` = (xyz, w) seen by unit normal `n`.
// A cap of solid angle 4 pi w around xyz / |xyz|, blended toward uniform occlusion w by
// directionality |xyz| / w (which drops below 1 where trilinear filtering mixes
// directions); both have mean w over all normals. Zero vectors are safe.
float aoDirectedOcclusion(vec4 dsa, vec3 n)
{
    float w = clamp(dsa.w, 0.0, 1.0);
    float len = length(dsa.xyz);
    float nlen = length(n);
    if (w <= 0.0)
        return 0.0;
    if (len <= 0.0 || nlen <= 0.0)
        return w;
    float directionality = min(len / w, 1.0);
    float cosTheta = clamp(dot(dsa.xyz, n) / (len * nlen), -1.0, 1.0);
    float cap = aoCapFormFactor(cosTheta, 1.0 - 2.0 * w);
    return mix(w, cap, directionality);
}

// Sample at volume coordinates uvw in [0, 1]^3 (0 outside) with a normal in the volume's
// object (mesh) space.
float aoVolumeOcclusionLocal(sampler3D volume, vec3 uvw, vec3 objectNormal)
{
    if (any(lessThan(uvw, vec3(0.0))) || any(greaterThan(uvw, vec3(1.0))))
        return 0.0;
    return aoDirectedOcclusion(texture(volume, uvw), objectNormal);
}

#endif
