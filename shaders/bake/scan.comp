#version 430
// Exclusive prefix sum of uint, in place, by blocks of SCAN_THREADS * SCAN_PER_THREAD elements (aogpu/gl/scan.py):
// u_mode 0 scans each block and writes its total to sums[block]; after the totals are
// scanned the same way, u_mode 1 adds sums[block] to every element of the block.
// The caller keeps every sum below 2^32.
#define SCAN_THREADS 256
#define SCAN_PER_THREAD 4
layout(local_size_x = SCAN_THREADS) in;

layout(std430, binding = 0) buffer Data { uint data[]; };
layout(std430, binding = 1) buffer Sums { uint sums[]; };  // one per block

uniform uint u_n;
uniform int u_mode;

shared uint s_total[SCAN_THREADS];

void main()
{
    uint block = gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x;
    uint lid = gl_LocalInvocationID.x;
    uint base = block * uint(SCAN_THREADS * SCAN_PER_THREAD) + lid * uint(SCAN_PER_THREAD);
    if (u_mode == 1) {  // uniform per dispatch: no barrier is skipped by part of a group
        uint add = sums[block];
        for (uint k = 0u; k < uint(SCAN_PER_THREAD); ++k)
            if (base + k < u_n)
                data[base + k] += add;
        return;
    }
    uint v[SCAN_PER_THREAD];
    uint total = 0u;
    for (uint k = 0u; k < uint(SCAN_PER_THREAD); ++k) {
        v[k] = base + k < u_n ? data[base + k] : 0u;
        total += v[k];
    }
    s_total[lid] = total;
    barrier();
    for (uint offset = 1u; offset < uint(SCAN_THREADS); offset <<= 1) {  // Hillis-Steele, inclusive
        uint x = lid >= offset ? s_total[lid - offset] : 0u;
        barrier();
        s_total[lid] += x;
        barrier();
    }
    uint running = s_total[lid] - total;
    for (uint k = 0u; k < uint(SCAN_PER_THREAD); ++k) {
        if (base + k < u_n)
            data[base + k] = running;
        running += v[k];
    }
    if (lid == uint(SCAN_THREADS - 1))
        sums[block] = s_total[lid];
}
