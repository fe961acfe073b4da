// Body of the bounce dialect probes (dialect_bounce_*.frag): calls the first-bounce library
// once per pixel so tests/test_bounce.py can compare each dialect with aogpu/evaluate.py.
//   u_inputs row 0: directed solid angle (xyz, w); row 1: normal; row 2: uvw in the volume.
//   out: (aoDirectedBounceLobes(dsa, u_light, u_up), the red and green channels of
//         aoVolumeBounceLocal(u_volume, uvw, n, u_light, u_up, u_albedo, u_lightColor, u_skyColor))
uniform sampler2D u_inputs;
uniform sampler3D u_volume;
uniform vec3 u_light;
uniform vec3 u_up;
uniform vec3 u_albedo;
uniform vec3 u_lightColor;
uniform vec3 u_skyColor;
out vec4 fragColor;

void main()
{
    int i = int(gl_FragCoord.x);
    vec4 dsa = texelFetch(u_inputs, ivec2(i, 0), 0);
    vec3 n = texelFetch(u_inputs, ivec2(i, 1), 0).xyz;
    vec3 uvw = texelFetch(u_inputs, ivec2(i, 2), 0).xyz;
    vec3 bounce = aoVolumeBounceLocal(u_volume, uvw, n, u_light, u_up, u_albedo, u_lightColor, u_skyColor);
    fragColor = vec4(aoDirectedBounceLobes(dsa, u_light, u_up), bounce.xy);
}
