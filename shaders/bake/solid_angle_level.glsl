// Solid-angle propagation: a pyramid cell as 3 vec4, (P+ xyz, A), (P- xyz, 0),
// (A * centroid xyz, 0), read from level 0's fixed-point sums (solid_angle_seeds.comp, 12
// uint per cell) or from a coarser level's floats. Level 0 stays in fixed point: only its
// few non-empty cells are ever read as floats (by the pool and the scatter).
struct LevelCell {
    vec4 p, n, m;
};

LevelCell fromSums(uint s0, uint s1, uint s2, uint s3, uint s4, uint s5, uint s6, uint s7,
                   uint s8, uint s9, uint s10, uint s11, float invScale)
{
    return LevelCell(vec4(float(s0), float(s1), float(s2), float(s3)) * invScale,
                     vec4(float(s4), float(s5), float(s6), float(s7)) * invScale,
                     vec4(float(s8), float(s9), float(s10), float(s11)) * invScale);
}

#define SA_FIXED_CELL(sums, c, invScale) fromSums(sums[12 * (c)], sums[12 * (c) + 1], sums[12 * (c) + 2], \
    sums[12 * (c) + 3], sums[12 * (c) + 4], sums[12 * (c) + 5], sums[12 * (c) + 6], sums[12 * (c) + 7], \
    sums[12 * (c) + 8], sums[12 * (c) + 9], sums[12 * (c) + 10], sums[12 * (c) + 11], invScale)
