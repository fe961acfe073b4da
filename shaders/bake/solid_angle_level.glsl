// Solid-angle propagation: a pyramid cell as 3 vec4, (P+ xyz, A), (P- xyz, 0),
// (A * centroid xyz, 0), read from level 0's fixed-point sums (solid_angle_seeds.comp, 12
// uint per cell, read as 3 uvec4) or from a coarser level's floats. Level 0 stays in fixed
// point: only its few non-empty cells are ever read as floats (by the pool and the scatter).
struct LevelCell {
    vec4 p, n, m;
};

// Level 0's sums of one cell, read as 3 uvec4 (SA_SUMS_UVEC4S; the seeds' 12 uint in the same
// order): llvmpipe makes every storage-buffer load a loop over the SIMD lanes, so 3 vector
// loads cost far less than 12 scalar ones.
#define SA_SUMS_UVEC4S 3

LevelCell fromSums(uvec4 p, uvec4 n, uvec4 m, float invScale)
{
    return LevelCell(vec4(p) * invScale, vec4(n) * invScale, vec4(m) * invScale);
}

#define SA_FIXED_CELL(sums4, c, invScale) fromSums(sums4[SA_SUMS_UVEC4S * (c)], \
    sums4[SA_SUMS_UVEC4S * (c) + 1], sums4[SA_SUMS_UVEC4S * (c) + 2], invScale)
