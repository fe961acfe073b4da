#version 430
// Conservative voxelisation, step 2: for this pixel (a column of cells along the dominant
// axis), test every cell the triangle's plane can reach over the pixel's closed square and
// record coverage and per-octant seeds with atomic max. Seeds are non-negative floats, so
// their bit patterns order like the values and atomicMax on uint is exact.
#include "bake/voxelize_common.glsl"

flat in vec3 g_a;
flat in vec3 g_b;
flat in vec3 g_c;
flat in int g_axis;
flat in vec4 g_seed_lo;
flat in vec4 g_seed_hi;

layout(std430, binding = 0) buffer Seeds { uint seeds[]; };     // [o][z][y][x], float bits
layout(std430, binding = 1) buffer Covered { uint covered[]; }; // [z][y][x], 0 or 1

float depthOf(vec3 p, int axis) { return axis == 0 ? p.x : (axis == 1 ? p.y : p.z); }

void main()
{
    ivec2 pix = ivec2(gl_FragCoord.xy);
    ivec2 planeRes = ivec2(projectToPlane(vec3(u_res), g_axis));
    if (pix.x >= planeRes.x || pix.y >= planeRes.y)
        return;
    int depthRes = int(depthOf(vec3(u_res), g_axis));

    // Depth of the triangle's plane at the pixel's four corners bounds the cells to test;
    // one extra cell each side absorbs float rounding (the exact test decides anyway).
    vec3 n = cross(g_b - g_a, g_c - g_a);
    vec2 nuv = projectToPlane(n, g_axis);
    float nw = depthOf(n, g_axis);
    vec2 auv = projectToPlane(g_a, g_axis);
    float aw = depthOf(g_a, g_axis);
    float wlo = -1e30, whi = 1e30;
    if (nw != 0.0) {  // zero only for a triangle that collapsed in float32: test its whole range
        wlo = 1e30;
        whi = -1e30;
        for (int i = 0; i < 4; ++i) {
            vec2 q = vec2(pix) + vec2(float(i & 1), float(i >> 1));
            float w = aw - dot(nuv, q - auv) / nw;
            wlo = min(wlo, w);
            whi = max(whi, w);
        }
    }
    float tlo = min(depthOf(g_a, g_axis), min(depthOf(g_b, g_axis), depthOf(g_c, g_axis)));
    float thi = max(depthOf(g_a, g_axis), max(depthOf(g_b, g_axis), depthOf(g_c, g_axis)));
    wlo = max(wlo, tlo);
    whi = min(whi, thi);
    int k0 = max(int(ceil(wlo)) - 2, 0);
    int k1 = min(int(floor(whi)) + 1, depthRes - 1);

    float seedArr[8] = float[8](g_seed_lo.x, g_seed_lo.y, g_seed_lo.z, g_seed_lo.w,
                                g_seed_hi.x, g_seed_hi.y, g_seed_hi.z, g_seed_hi.w);
    int nCells = u_res.x * u_res.y * u_res.z;
    for (int k = k0; k <= k1; ++k) {
        ivec3 cell = cellFromPlane(pix, k, g_axis);
        if (!triangleTouchesBox(vec3(cell) + 0.5, 0.5, g_a, g_b, g_c))
            continue;
        int idx = (cell.z * u_res.y + cell.y) * u_res.x + cell.x;
        covered[idx] = 1u;
        for (int o = 0; o < 8; ++o) {
            if (seedArr[o] > 0.0)
                atomicMax(seeds[o * nCells + idx], floatBitsToUint(seedArr[o]));
        }
    }
}
