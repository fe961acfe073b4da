#version 430
// Per cell: W = mean of the 8 swept values; D = sum of v_o * (-s_o) points toward the
// occluders. Stores the directed solid angle (D_hat * W, W). Mirrors aogpu.reference.encode.
#include "lib/conventions.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer Swept { float swept[]; };  // [o][z][y][x]
layout(rgba32f, binding = 0) writeonly uniform image3D u_volume;

uniform ivec3 u_res;

void main()
{
    int nCells = u_res.x * u_res.y * u_res.z;
    int cell = int(gl_GlobalInvocationID.x);
    if (cell >= nCells)
        return;
    float total = 0.0;
    vec3 d = vec3(0.0);
    for (int o = 0; o < 8; ++o) {
        float v = swept[o * nCells + cell];
        total += v;
        d -= v * aoOctantSign(o);
    }
    float w = total * 0.125;
    float len = length(d);
    vec3 xyz = d * (w / max(len, AO_DIRECTION_EPSILON));
    int x = cell % u_res.x;
    int y = (cell / u_res.x) % u_res.y;
    int z = cell / (u_res.x * u_res.y);
    imageStore(u_volume, ivec3(x, y, z), vec4(xyz, w));
}
