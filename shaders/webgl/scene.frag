#version 300 es
// WebGL2 sample: simple sky/sun shading with the AO volume of one model darkening the
// ambient term of everything drawn (the model itself and the ground under it).
precision highp float;
precision highp int;
precision highp sampler3D;
#include "lib/ao_volume.glsl"

uniform sampler3D u_volume;       // RGBA16F, or RGBA8 with u_rgba8 = 1 (xyz stored as xyz*0.5+0.5)
uniform int u_rgba8;
uniform mat4 u_worldToVolume;     // world -> the volume's uvw in [0,1]^3
uniform mat3 u_worldToVolumeNormal; // world normal -> the volume's object space: transpose(mat3(objectToWorld))
uniform int u_aoEnabled;
uniform int u_mode;               // 0: shaded scene; 1: the visibility 1 - occlusion as grey
uniform vec3 u_albedo;
uniform vec3 u_sunDir;            // toward the sun, world space, unit
in vec3 v_world;
in vec3 v_worldNormal;
out vec4 fragColor;

float volumeOcclusion(vec3 worldPos, vec3 worldNormal)
{
    vec3 uvw = (u_worldToVolume * vec4(worldPos, 1.0)).xyz;
    vec3 objectNormal = u_worldToVolumeNormal * worldNormal;
    if (u_rgba8 == 0)
        return aoVolumeOcclusionLocal(u_volume, uvw, objectNormal);
    // RGBA8 volumes: same bounds test, then undo the bias before the library's evaluation.
    if (any(lessThan(uvw, vec3(0.0))) || any(greaterThan(uvw, vec3(1.0))))
        return 0.0;
    vec4 t = texture(u_volume, uvw);
    return aoDirectedOcclusion(vec4(t.xyz * 2.0 - 1.0, t.w), objectNormal);
}

void main()
{
    vec3 n = normalize(v_worldNormal);
    if (!gl_FrontFacing)
        n = -n;  // thin geometry (leaves) is lit from both sides
    float occlusion = u_aoEnabled != 0 ? volumeOcclusion(v_world, n) : 0.0;
    float visibility = 1.0 - occlusion;
    if (u_mode == 1) {
        fragColor = vec4(vec3(visibility), 1.0);
        return;
    }
    // The AO term scales the ambient (sky) light only; direct sunlight keeps its own shadowing.
    vec3 sky = mix(vec3(0.25, 0.23, 0.20), vec3(0.80, 0.88, 1.00), 0.5 + 0.5 * n.y);
    vec3 ambient = sky * visibility;
    vec3 sun = vec3(1.0, 0.95, 0.85) * 0.45 * max(dot(n, u_sunDir), 0.0);
    vec3 color = u_albedo * (ambient + sun);
    fragColor = vec4(pow(color, vec3(1.0 / 2.2)), 1.0);  // linear -> display (canvas is sRGB)
}
