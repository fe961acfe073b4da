#version 430
// Distance propagation, one work group per octant, rows along x' walked by each invocation,
// a barrier per anti-diagonal y' + z' = d (the layout of sweep_rows.comp, for CPU devices),
// from the occupied box's first cell on (sweep_frame.glsl).
#include "bake/distance_sweep_common.glsl"

#ifndef SWEEP_LOCAL_SIZE
#define SWEEP_LOCAL_SIZE 64
#endif
layout(local_size_x = SWEEP_LOCAL_SIZE) in;

uniform ivec2 u_diagonals;  // anti-diagonals [x, y) of this dispatch (llvmpipe's loop limit)

void main()
{
    int o = int(gl_WorkGroupID.x);
    ivec3 s = ivec3(aoOctantSign(o));
    int nx = u_res.x, ny = u_res.y, nz = u_res.z;
    ivec3 first = firstCell(s);
    if (u_occupied_hi.x < u_occupied_lo.x)
        return;  // empty box: every cell keeps -1
    for (int d = max(u_diagonals.x, first.y + first.z); d < u_diagonals.y; ++d) {
        int zFirst = max(first.z, d - (ny - 1));
        int zLast = min(d - first.y, nz - 1);
        for (int zf = zFirst + int(gl_LocalInvocationID.x); zf <= zLast; zf += SWEEP_LOCAL_SIZE) {
            int yf = d - zf;
            int y = unflip(yf, s.y, ny);
            int z = unflip(zf, s.z, nz);
            int previous = -1;  // the row's last cell's nearest: its x candidate, in a register
            for (int xf = first.x; xf < nx; ++xf)
                previous = propagateCell(o, s, ivec3(unflip(xf, s.x, nx), y, z), ivec3(xf, yf, zf), previous);
        }
        memoryBarrierImage();
        barrier();
    }
}
