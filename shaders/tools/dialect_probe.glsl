// Body of the dialect probes (dialect_*.frag): the wrapper gives #version, precision and the
// library; this calls the library's entry points once per pixel so a test can compare each
// dialect's numbers with aogpu/evaluate.py.
//   u_inputs row 0: directed solid angle (xyz, w); row 1: normal; row 2: uvw in the volume.
//   out: (aoDirectedOcclusion, aoVolumeOcclusionLocal, aoCapFormFactor(normal.x, normal.y),
//         aoVolumeDistanceScaled(u_volume, identity, uvw, 1 + |normal.z|): the volume's .r as a field)
uniform sampler2D u_inputs;
uniform sampler3D u_volume;
out vec4 fragColor;

void main()
{
    int i = int(gl_FragCoord.x);
    vec4 dsa = texelFetch(u_inputs, ivec2(i, 0), 0);
    vec3 n = texelFetch(u_inputs, ivec2(i, 1), 0).xyz;
    vec3 uvw = texelFetch(u_inputs, ivec2(i, 2), 0).xyz;
    fragColor = vec4(aoDirectedOcclusion(dsa, n),
                     aoVolumeOcclusionLocal(u_volume, uvw, n),
                     aoCapFormFactor(clamp(n.x, -1.0, 1.0), clamp(n.y, -1.0, 1.0)),
                     aoVolumeDistanceScaled(u_volume, mat4(1.0), uvw, 1.0 + abs(n.z)));
}
