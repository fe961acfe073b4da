// Solid-angle propagation: a pyramid cell as 4 vec4 (aogpu.solid_angle.VEC4_PER_CELL):
// (a xyz, A), (T_xx, T_yy, T_zz, S), (T_xy, T_xz, T_yz, 0), (A * centroid xyz, 0), a the net
// area vector, A the area, S and T the area tensor; read from level 0's fixed-point sums
// (solid_angle_seeds.comp, 16 words per cell, read as 4 uvec4, a and T's off-diagonal signed)
// or from a coarser level's floats. Level 0 stays in fixed point: only its few non-empty cells
// are ever read as floats (by the pool and the scatter).
struct LevelCell {
    vec4 p, n, t, m;
};

// Level 0's sums of one cell, read as 4 uvec4 (SA_SUMS_UVEC4S; the seeds' 16 words in the same
// order): llvmpipe makes every storage-buffer load a loop over the SIMD lanes, so 4 vector
// loads cost far less than 16 scalar ones.
#define SA_SUMS_UVEC4S 4

LevelCell fromSums(uvec4 p, uvec4 n, uvec4 t, uvec4 m, float invScale)
{
    // a and T's off-diagonal are two's complement sums; A, S, T's diagonal and the moment are
    // not negative.
    return LevelCell(vec4(vec3(ivec3(p.xyz)), float(p.w)) * invScale, vec4(n) * invScale,
                     vec4(vec3(ivec3(t.xyz)), 0.0) * invScale, vec4(m) * invScale);
}

#define SA_FIXED_CELL(sums4, c, invScale) fromSums(sums4[SA_SUMS_UVEC4S * (c)], \
    sums4[SA_SUMS_UVEC4S * (c) + 1], sums4[SA_SUMS_UVEC4S * (c) + 2], sums4[SA_SUMS_UVEC4S * (c) + 3], invScale)

#define SA_FLOAT_CELL(cells, c) LevelCell(cells[4 * (c)], cells[4 * (c) + 1], cells[4 * (c) + 2], cells[4 * (c) + 3])
