#version 410 core
// aogpu's offscreen renderer: one mesh (or the ground) with its model matrix. Positions and
// normals go to the fragment shader in world space, where the AO volumes are evaluated.

in vec3 in_position;
in vec3 in_normal;

uniform mat4 u_model;           // mesh -> world: rotation, uniform scale, translation
uniform mat3 u_normalMatrix;    // the rotation part of u_model (normals stay unit-free)
uniform mat4 u_viewProjection;  // world -> clip

out vec3 v_worldPos;
out vec3 v_worldNormal;

void main()
{
    vec4 world = u_model * vec4(in_position, 1.0);
    v_worldPos = world.xyz;
    v_worldNormal = u_normalMatrix * in_normal;
    gl_Position = u_viewProjection * world;
}
