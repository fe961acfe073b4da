#version 430
// The 8 diagonal sweeps, one dispatch per anti-diagonal plane x' + y' + z' = k of the
// flipped frames; every cell of a plane (in all 8 octants at once) is independent. Many
// small invocations and one barrier per plane: the layout a GPU wants.
#include "bake/sweep_common.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;
uniform int u_plane;

void main()
{
    int o = int(gl_WorkGroupID.z);
    ivec3 s = ivec3(aoOctantSign(o));
    ivec3 first = firstCell(s);
    int xf = int(gl_GlobalInvocationID.x), yf = int(gl_GlobalInvocationID.y);
    int zf = u_plane - xf - yf;
    if (xf >= u_res.x || yf >= u_res.y || zf < 0 || zf >= u_res.z)
        return;
    if (u_occupied_hi.x < u_occupied_lo.x || any(lessThan(ivec3(xf, yf, zf), first)))
        return;  // upstream of the start box: keeps the buffer's value
    int x = unflip(xf, s.x, u_res.x), y = unflip(yf, s.y, u_res.y), z = unflip(zf, s.z, u_res.z);
    float w = seedValue(o, x, y, z);
    float a = xf > 0 ? sweptValue(o, x - s.x, y, z) : 0.0;
    float b = yf > 0 ? sweptValue(o, x, y - s.y, z) : 0.0;
    float c = zf > 0 ? sweptValue(o, x, y, z - s.z) : 0.0;
    sweepCell(o, x, y, z, w, a, b, c);
}
