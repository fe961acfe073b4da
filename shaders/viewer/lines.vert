#version 410 core
// aogpu viewer: coloured line segments in world space (the volumes' boxes).

in vec3 in_position;
in vec3 in_color;

uniform mat4 u_viewProjection;  // world -> clip

out vec3 v_color;

void main()
{
    v_color = in_color;
    gl_Position = u_viewProjection * vec4(in_position, 1.0);
}
