#version 410 core
// aogpu viewer: covered cells, coloured by their largest octant seed, lit by one fixed light so
// the cube faces read. A cell's largest seed is (|n.x| + |n.y| + |n.z|) / sqrt(3) of its most
// diagonal unit normal, within [1/sqrt(3), 1]: light orange where the surface is axis-aligned,
// deep red where it runs diagonally (where the seed is largest).

in vec3 v_normal;
in float v_seed;

uniform vec3 u_lightDirection;  // unit, world, toward the light

out vec4 out_color;

void main()
{
    float t = clamp((v_seed * sqrt(3.0) - 1.0) / (sqrt(3.0) - 1.0), 0.0, 1.0);
    vec3 albedo = mix(vec3(1.0, 0.80, 0.45), vec3(0.75, 0.10, 0.08), t);
    float light = 0.45 + 0.55 * max(dot(normalize(v_normal), u_lightDirection), 0.0);
    out_color = vec4(albedo * light, 1.0);
}
