#version 430
// Writes the GLSL side of the conventions so a test can compare them with aogpu/grid.py.
#include "lib/conventions.glsl"

layout(local_size_x = 8) in;
layout(std430, binding = 0) writeonly buffer Out { vec4 signs[]; };

void main()
{
    int o = int(gl_LocalInvocationID.x);
    signs[o] = vec4(aoOctantSign(o), AO_DIRECTION_EPSILON);
}
