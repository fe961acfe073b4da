#version 430
// The 8 diagonal sweeps, one work group per octant. In the octant's flipped frame every
// cell depends on its neighbours at x-1, y-1 and z-1. Each invocation walks whole rows
// along x; rows on one anti-diagonal y + z = d are independent, so the group advances
// d by d with a barrier between. This suits CPU-like devices (few barriers, long
// sequential runs); see NOTES.md for measured layouts.
#include "lib/conventions.glsl"
#include "bake/combine.glsl"

// AO_EXCLUDE_SELF 1: Willmott's self-occlusion-free variant. A cell stores what its
// upstream neighbours show it, out = C(a', b', c') with a' = seed_a + (1 - seed_a) * out_a,
// leaving its own seed out; a' is rebuilt from the neighbour's stored out and its seed.
#ifndef AO_EXCLUDE_SELF
#define AO_EXCLUDE_SELF 0
#endif

#ifndef SWEEP_LOCAL_SIZE
#define SWEEP_LOCAL_SIZE 64
#endif
layout(local_size_x = SWEEP_LOCAL_SIZE) in;

layout(std430, binding = 0) readonly buffer Seeds { uint seeds[]; };  // [o][z][y][x], float bits
layout(std430, binding = 1) coherent buffer Swept { float swept[]; }; // [o][z][y][x]

uniform ivec3 u_res;  // (nx, ny, nz)

int cellIndex(int o, int x, int y, int z)
{
    return ((o * u_res.z + z) * u_res.y + y) * u_res.x + x;
}

// The swept value v of an upstream cell, whichever of v or out the buffer holds.
float upstream(int o, int x, int y, int z)
{
    int i = cellIndex(o, x, y, z);
#if AO_EXCLUDE_SELF
    float w = uintBitsToFloat(seeds[i]);
    return w + (1.0 - w) * swept[i];
#else
    return swept[i];
#endif
}

void main()
{
    int o = int(gl_WorkGroupID.x);
    ivec3 s = ivec3(aoOctantSign(o));
    int nx = u_res.x, ny = u_res.y, nz = u_res.z;
    for (int d = 0; d <= ny + nz - 2; ++d) {
        int zFirst = max(0, d - (ny - 1));
        int zLast = min(d, nz - 1);
        for (int zf = zFirst + int(gl_LocalInvocationID.x); zf <= zLast; zf += SWEEP_LOCAL_SIZE) {
            int yf = d - zf;
            int y = s.y > 0 ? yf : ny - 1 - yf;
            int z = s.z > 0 ? zf : nz - 1 - zf;
            float prev = 0.0;  // neighbours outside the grid count as 0
            for (int xf = 0; xf < nx; ++xf) {
                int x = s.x > 0 ? xf : nx - 1 - xf;
                float w = uintBitsToFloat(seeds[cellIndex(o, x, y, z)]);
                float b = yf > 0 ? upstream(o, x, y - s.y, z) : 0.0;
                float c = zf > 0 ? upstream(o, x, y, z - s.z) : 0.0;
                float seen = aoCombine(prev, b, c);
                float v = w + (1.0 - w) * seen;
#if AO_EXCLUDE_SELF
                swept[cellIndex(o, x, y, z)] = seen;
#else
                swept[cellIndex(o, x, y, z)] = v;
#endif
                prev = v;
            }
        }
        memoryBarrierBuffer();
        barrier();
    }
}
