#version 430
// Distance propagation, one dispatch per anti-diagonal plane x' + y' + z' = k for all 8
// octants at once (the layout of sweep_planes.comp, for GPUs).
#include "bake/distance_sweep_common.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;
uniform int u_plane;

void main()
{
    int o = int(gl_WorkGroupID.z);
    ivec3 s = ivec3(aoOctantSign(o));
    int xf = int(gl_GlobalInvocationID.x), yf = int(gl_GlobalInvocationID.y);
    int zf = u_plane - xf - yf;
    if (xf >= u_res.x || yf >= u_res.y || zf < 0 || zf >= u_res.z)
        return;
    if (u_occupied_hi.x < u_occupied_lo.x || any(lessThan(ivec3(xf, yf, zf), firstCell(s))))
        return;  // no occupied cell upstream: it keeps -1
    ivec3 p = ivec3(unflip(xf, s.x, u_res.x), unflip(yf, s.y, u_res.y), unflip(zf, s.z, u_res.z));
    ivec3 f = ivec3(xf, yf, zf);
    propagateCell(o, s, p, f, upstream(o, s, p, f, ivec3(1, 0, 0)));
}
