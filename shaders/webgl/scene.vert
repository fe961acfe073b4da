#version 300 es
// WebGL2 sample (examples/webgl/): model and ground plane, world space out to the fragment
// shader, which evaluates the AO volume there.
precision highp float;

uniform mat4 u_viewProj;   // world -> clip
uniform mat4 u_model;      // this draw's object -> world
in vec3 a_position;        // object space
in vec3 a_normal;          // object space
out vec3 v_world;
out vec3 v_worldNormal;

void main()
{
    vec4 world = u_model * vec4(a_position, 1.0);
    v_world = world.xyz;
    // Normals go with the inverse transpose; u_model here is rotation + uniform scale.
    v_worldNormal = mat3(u_model) * a_normal;
    gl_Position = u_viewProj * world;
}
