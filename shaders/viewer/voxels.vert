#version 410 core
// aogpu viewer: the voxelised coverage, one instanced cube per covered cell.

in vec3 in_position;            // unit cube corner, [-0.5, 0.5]^3
in vec3 in_normal;
in vec3 in_cell;                // cell centre, mesh units
in float in_seed;               // the cell's largest octant seed, [1/sqrt(3), 1] where covered

uniform vec3 u_cellSize;        // mesh units per cell, per axis
uniform mat4 u_model;           // mesh -> world
uniform mat3 u_normalMatrix;    // rotation part of u_model
uniform mat4 u_viewProjection;

out vec3 v_normal;
out float v_seed;

void main()
{
    // Shrink each cube a little so neighbouring cells stay distinguishable.
    vec3 mesh = in_cell + in_position * u_cellSize * 0.86;
    v_normal = u_normalMatrix * in_normal;
    v_seed = in_seed;
    gl_Position = u_viewProjection * (u_model * vec4(mesh, 1.0));
}
