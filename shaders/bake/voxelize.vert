#version 430
// Vertices arrive in grid coordinates (cells from the volume's lower corner).
in vec3 in_grid;
out vec3 v_grid;

void main()
{
    v_grid = in_grid;
    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
