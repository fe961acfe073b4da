#version 430
// The 8 diagonal sweeps, one work group per octant. Each invocation walks whole rows along
// x'; rows on one anti-diagonal y' + z' = d are independent, so the group advances d by d
// with a barrier between. Suits CPU-like devices (few barriers, long sequential runs).
#include "bake/sweep_common.glsl"

#ifndef SWEEP_LOCAL_SIZE
#define SWEEP_LOCAL_SIZE 64
#endif
layout(local_size_x = SWEEP_LOCAL_SIZE) in;

// Anti-diagonals d in [x, y) run in this dispatch. aogpu.sweep splits the sweep into several
// dispatches so no invocation loops more than llvmpipe's limit of 65535 iterations (beyond
// it the loops silently stop: measured at 256 x 256 x 1, where whole rows stayed unwritten).
uniform ivec2 u_diagonals;

void main()
{
    int o = int(gl_WorkGroupID.x);
    ivec3 s = ivec3(aoOctantSign(o));
    int nx = u_res.x, ny = u_res.y, nz = u_res.z;
    ivec3 first = firstCell(s);
    if (u_occupied_hi.x < u_occupied_lo.x)
        return;  // empty box: nothing to compute
    for (int d = max(u_diagonals.x, first.y + first.z); d < u_diagonals.y; ++d) {
        int zFirst = max(first.z, d - (ny - 1));
        int zLast = min(d - first.y, nz - 1);
        for (int zf = zFirst + int(gl_LocalInvocationID.x); zf <= zLast; zf += SWEEP_LOCAL_SIZE) {
            int yf = d - zf;
            int y = unflip(yf, s.y, ny);
            int z = unflip(zf, s.z, nz);
            bool hasY = yf > 0, hasZ = zf > 0;  // neighbours outside the grid count as 0
            float prev = first.x > 0 ? sweptValue(o, unflip(first.x - 1, s.x, nx), y, z) : 0.0;
            for (int xf = first.x; xf < nx; ++xf) {
                int x = unflip(xf, s.x, nx);
                float w = seedValue(o, x, y, z);
                float b = hasY ? sweptValue(o, x, y - s.y, z) : 0.0;
                float c = hasZ ? sweptValue(o, x, y, z - s.z) : 0.0;
                prev = sweepCell(o, x, y, z, w, prev, b, c);
            }
        }
        memoryBarrierImage();
        barrier();
    }
}
