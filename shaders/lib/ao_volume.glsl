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
//
// Entry point for engines:
//   float aoVolumeOcclusion(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal)
// worldToVolume maps world space to the volume's uvw in [0, 1]^3: (uvw-from-mesh) times the
// inverse of the object's model matrix, which may rotate, translate and scale uniformly.
// Points outside the volume get exactly 0; the term fades to 0 over the outer
// AO_BORDER_FADE_TEXELS texels so the box's faces leave no seam.
//
// Switches (#define before including):
//   AO_FORM_FACTOR         AO_FORM_FACTOR_EXACT (default): Snyder's horizon-clipped cap;
//                          AO_FORM_FACTOR_FAST: a blend of UE4's horizon wrap and the chord,
//                          no inverse trig, within 0.014 of the exact form factor.
//   AO_BORDER_FADE_TEXELS  width of the border fade in texels (default 3.0; 0.0 turns it off).
//   AO_NORMAL_OFFSET_TEXELS  read the volume this many texels out along the normal (default
//                          0.0: read at the point). Volumes that keep each cell's own seed
//                          (Willmott's published sweep, ray-cast bakes) darken open surfaces
//                          with their own cell's occlusion; 1.0 avoids that for them. The
//                          default bake leaves the own seed out, and measured against ray-traced
//                          ground truth an offset of 1.0 costs it accuracy (BENCHMARKS.md).
// OpenGL ES 3.00 has no default precision for sampler3D: declare
//   precision highp float; precision highp sampler3D;
// before including this file.
#ifndef AOGPU_AO_VOLUME_GLSL
#define AOGPU_AO_VOLUME_GLSL

#define AO_PI 3.14159265358979

#define AO_FORM_FACTOR_EXACT 0
#define AO_FORM_FACTOR_FAST 1
#ifndef AO_FORM_FACTOR
#define AO_FORM_FACTOR AO_FORM_FACTOR_EXACT
#endif

#ifndef AO_NORMAL_OFFSET_TEXELS
#define AO_NORMAL_OFFSET_TEXELS 0.0
#endif

#ifndef AO_BORDER_FADE_TEXELS
#define AO_BORDER_FADE_TEXELS 3.0
#endif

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

// The cheap variant of aoSmallCapFormFactor: exact outside the horizon band
// |cosTheta| < sinAlpha; inside it, UE4's quadratic horizon wrap (Karis 2013), which is right
// for narrow caps, blended toward the chord, which is exact for a hemisphere. The blend weight
// (1 - cosAlpha)^2.5 was fitted on a 1601^2 grid of (cosTheta, cosAlpha): largest error 0.0136,
// mean 0.003, continuous in both arguments (also across the hemisphere, via aoCapFormFactor).
float aoSmallCapFormFactorFast(float cosTheta, float cosAlpha)
{
    float sin2Alpha = max(1.0 - cosAlpha * cosAlpha, 0.0);
    float sinAlpha = sqrt(sin2Alpha);
    if (cosTheta >= sinAlpha)
        return cosTheta * sin2Alpha;
    if (cosTheta <= -sinAlpha)
        return 0.0;
    float u = 1.0 - cosAlpha;
    float t = u * u * sqrt(u);                     // 0 for a point cap, 1 for a hemisphere
    float h = cosTheta + sinAlpha;                 // in (0, 2 sinAlpha): sinAlpha > 0 here
    float wrap = h * h / (4.0 * sinAlpha);
    float chord = 0.5 * h;
    return clamp(sin2Alpha * mix(wrap, chord, t), 0.0, 1.0);
}

float aoSmallCapFormFactorSelected(float cosTheta, float cosAlpha)
{
#if AO_FORM_FACTOR == AO_FORM_FACTOR_FAST
    return aoSmallCapFormFactorFast(cosTheta, cosAlpha);
#else
    return aoSmallCapFormFactor(cosTheta, cosAlpha);
#endif
}

// Any cap: one larger than a hemisphere is the sphere minus the opposite small cap, and
// the whole sphere's form factor is 1. AO_FORM_FACTOR picks the small-cap function.
float aoCapFormFactor(float cosTheta, float cosAlpha)
{
    if (cosAlpha >= 0.0)
        return aoSmallCapFormFactorSelected(cosTheta, cosAlpha);
    return 1.0 - aoSmallCapFormFactorSelected(-cosTheta, -cosAlpha);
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

// 1 deep inside the volume, falling smoothly (smoothstep) to 0 at its faces over
// AO_BORDER_FADE_TEXELS texels; `size` is the texture size in texels.
float aoBorderFade(vec3 uvw, vec3 size)
{
    float width = float(AO_BORDER_FADE_TEXELS);
    if (width <= 0.0)
        return 1.0;
    vec3 d = min(uvw, vec3(1.0) - uvw) * size;     // texels to the nearest face, per axis
    float t = clamp(min(min(d.x, d.y), d.z) / width, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// The step from a surface point to where it reads the volume: AO_NORMAL_OFFSET_TEXELS texels
// along the unit object-space normal, per axis in that axis' texels. It moves the read out of
// the cell that the surface itself seeded, which would otherwise darken open surfaces.
vec3 aoNormalOffset(vec3 objectNormal, vec3 size)
{
    float len = length(objectNormal);
    if (len <= 0.0)
        return vec3(0.0);
    return (float(AO_NORMAL_OFFSET_TEXELS) / len) * objectNormal / size;
}

// Sample at volume coordinates uvw in [0, 1]^3 (0 outside) with a normal in the volume's
// object (mesh) space. The inside test is written so that NaN coordinates fail it too.
float aoVolumeOcclusionLocal(sampler3D volume, vec3 uvw, vec3 objectNormal)
{
    if (!(all(greaterThanEqual(uvw, vec3(0.0))) && all(lessThanEqual(uvw, vec3(1.0)))))
        return 0.0;
    vec3 size = vec3(textureSize(volume, 0));
    float fade = aoBorderFade(uvw, size);
    if (fade <= 0.0)
        return 0.0;
    vec3 at = uvw + aoNormalOffset(objectNormal, size);
    return fade * aoDirectedOcclusion(texture(volume, at), objectNormal);
}

// A world-space normal brought into the volume's object (mesh) space. With L = mat3(worldToVolume)
// = diag(1 / extent) * R^T / s for a model matrix of rotation R, uniform scale s and any
// translation, row i of L has length 1 / (extent_i * s), so (L n)_i / |row_i(L)| = (R^T n)_i:
// the object-space normal, whatever the cell shape. Not normalised (aoDirectedOcclusion does
// that); a zero normal or a degenerate matrix gives a zero vector, which is safe there.
vec3 aoObjectNormal(mat4 worldToVolume, vec3 worldNormal)
{
    mat3 l = mat3(worldToVolume);
    vec3 rowLength = vec3(length(vec3(l[0][0], l[1][0], l[2][0])),
                          length(vec3(l[0][1], l[1][1], l[2][1])),
                          length(vec3(l[0][2], l[1][2], l[2][2])));
    vec3 ln = l * worldNormal;
    return vec3(rowLength.x > 0.0 ? ln.x / rowLength.x : 0.0,
                rowLength.y > 0.0 ? ln.y / rowLength.y : 0.0,
                rowLength.z > 0.0 ? ln.z / rowLength.z : 0.0);
}

// The engine entry point: occlusion in [0, 1] at a world-space point and normal.
float aoVolumeOcclusion(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal)
{
    vec3 uvw = (worldToVolume * vec4(worldPos, 1.0)).xyz;
    return aoVolumeOcclusionLocal(volume, uvw, aoObjectNormal(worldToVolume, worldNormal));
}

#endif
