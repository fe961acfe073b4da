#version 430
// Solid-angle propagation: the pyramid. Each cell of a level that holds surface (A > 0) is
// appended to the level's list of sources, for the scatter (solid_angle_scatter.comp); the
// list's order depends on scheduling, the sums the scatter makes of it do not (integer
// atomics). u_mode 0: level 0, which stays in its fixed-point sums, only listed (level 1's
// pass lists it where there is a level 1). Else the
// next level from the one below (2x2x2 children; missing children count as 0), from the
// fixed-point sums (u_mode 1) or a float level (u_mode 2). Areas, S and T are in units of the
// level's cell face (children / 4), moments about the coarse low corner in coarse cells. Mirrors
// aogpu.reference.propagate_tensor.pool_tensor, which keeps the children whose area is 0 (see
// below: they differ by last-place units at most). The 4th vec4's w (0 at level 0) carries the
// surface's second moment for the "visibility-finer" composition: sum over the parts of
// A * sum_i (cell_i x_i)^2, x from the cell's low corner in cells, cell_i the level's cell edge
// in the kernels' unit (aogpu.solid_angle.kernel_cells;
// aogpu.reference.propagate_visibility.pool_second_moments keeps it per axis;
// its trace is what the kernel uses). Level 0's surface counts at its cell's centroid.
#include "bake/solid_angle_level.glsl"

#include "bake/cell_group.glsl"

layout(std430, binding = 0) readonly buffer Fine { vec4 fine[]; };
layout(std430, binding = 1) readonly buffer Sums { uvec4 sums[]; };  // [cell][SA_SUMS_UVEC4S]
layout(std430, binding = 2) writeonly buffer Coarse { vec4 coarse[]; };
layout(std430, binding = 3) buffer Sources { uint n_sources; uint sources[]; };
// u_mode 1 also lists level 0's non-empty cells, the children it reads anyway, so level 0
// needs no pass of its own (u_mode 0 remains for a one-level pyramid).
layout(std430, binding = 4) buffer Sources0 { uint n_sources0; uint sources0[]; };

uniform ivec3 u_fine_res;    // (nx, ny, nz)
uniform ivec3 u_coarse_res;
uniform int u_mode;
uniform float u_inv_fixed_scale;
uniform vec3 u_fine_cell;    // the finer level's cell edges, the kernels' unit

void appendSource(int cell, float area)
{
    if (area > 0.0)
        sources[atomicAdd(n_sources, 1u)] = uint(cell);
}

void main()
{
    ivec3 c = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(c, u_coarse_res)))
        return;
    int cell = (c.z * u_coarse_res.y + c.y) * u_coarse_res.x + c.x;
    if (u_mode == 0) {
        appendSource(cell, float(sums[SA_SUMS_UVEC4S * cell].w));
        return;
    }
    vec4 p = vec4(0.0), n = vec4(0.0), t = vec4(0.0), m = vec4(0.0);
    for (int i = 0; i < 8; ++i) {
        ivec3 shift = ivec3(i & 1, (i >> 1) & 1, i >> 2);
        ivec3 f = 2 * c + shift;
        if (any(greaterThanEqual(f, u_fine_res)))
            continue;
        int idx = (f.z * u_fine_res.y + f.y) * u_fine_res.x + f.x;
        // The child's area first: most cells hold no surface, so the other three vec4 of
        // a cell whose area is 0 are not read (llvmpipe pays each storage-buffer load per
        // lane). Such a cell is dropped, as the scatter drops it from its sources: one-sided
        // it holds nothing beyond last-place rounding (every channel is at most its area, in
        // grid units, but each is rounded apart); two-sided seeds (S and T doubled) can leave
        // a unit in the last place of S and T there.
        float area = u_mode == 1 ? float(sums[SA_SUMS_UVEC4S * idx].w) : fine[4 * idx].w;
        if (area == 0.0)
            continue;
        LevelCell child;  // a branch, not a select, so only one of the two is read
        if (u_mode == 1)
            child = SA_FIXED_CELL(sums, idx, u_inv_fixed_scale);
        else
            child = SA_FLOAT_CELL(fine, idx);
        if (u_mode == 1)
            sources0[atomicAdd(n_sources0, 1u)] = uint(idx);
        p += child.p * 0.25;
        n += child.n * 0.25;
        t += child.t * 0.25;
        m.xyz += (child.m.xyz + child.p.w * vec3(shift)) * 0.125;
        // About the coarse corner: M2 + 2 s M1 + s^2 A per axis (child cells), in the kernels' unit,
        // over 4 (areas in the coarse face's units). Level 0: M2 = M1^2 / A.
        vec3 cell2 = u_fine_cell * u_fine_cell;
        float second = u_mode == 1 ? dot(cell2, child.m.xyz * child.m.xyz) / child.p.w : child.m.w;
        vec3 s = vec3(shift);
        m.w += (second + dot(cell2, 2.0 * s * child.m.xyz + s * s * child.p.w)) * 0.25;
    }
    coarse[4 * cell] = p;
    coarse[4 * cell + 1] = n;
    coarse[4 * cell + 2] = t;
    coarse[4 * cell + 3] = m;
    appendSource(cell, p.w);
}
