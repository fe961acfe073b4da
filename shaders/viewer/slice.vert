#version 410 core
// aogpu viewer: a plane through one object's volume, given in the volume's uvw ([0, 1]^3).

in vec3 in_uvw;

uniform vec3 u_lo;              // volume bounds, mesh units
uniform vec3 u_hi;
uniform mat4 u_model;           // mesh -> world
uniform mat4 u_viewProjection;  // world -> clip

out vec3 v_uvw;

void main()
{
    v_uvw = in_uvw;
    vec3 mesh = u_lo + in_uvw * (u_hi - u_lo);
    gl_Position = u_viewProjection * (u_model * vec4(mesh, 1.0));
}
