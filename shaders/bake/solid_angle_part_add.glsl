// Adding to the receivers' sums of solid_angle_part.glsl: include after declaring them as
// `buffer Parts { SolidAnglePart parts[]; }` (solid_angle_scatter.comp, and the own cell's
// sums in solid_angle_seeds.comp).

// value (any sign) into the 64-bit sum with 32 fraction bits: exact, so the sum does not
// depend on the order of the atomics. The pair's (high, low) in two's complement is added as a
// signed low word, (high + the low word's sign bit) * 2^32 + int(low), so a small value of
// either sign costs one atomic; a signed overflow of the low word moves 2^32 into the high.
void addDirection(int r, int axis, float value)
{
    float magnitude = abs(value);
    float whole = floor(magnitude);
    uint low = uint((magnitude - whole) * 4294967296.0);  // exact: a float's fraction, scaled
    int high = int(whole);
    if (value < 0.0) {  // two's complement of (high, low)
        high = low == 0u ? -high : -high - 1;
        low = 0u - low;
    }
    high += int(low >> 31u);
    int signedLow = int(low);
    if (signedLow != 0) {
        uint before = uint(atomicAdd(parts[r].dirLow[axis], signedLow));
        uint after = before + low;
        if ((((before ^ after) & (low ^ after)) >> 31u) != 0u)
            high += signedLow > 0 ? 1 : -1;
    }
    if (high != 0)
        atomicAdd(parts[r].dirHigh[axis], high);
}

// value >= 0 (sr) into F or B (`index`, solid_angle_part.glsl) of receiver r at fixed-point
// `scale`, the word saturating at OCTANT_SR: the sum of such addends, however ordered, is
// min(sum, OCTANT_SR), the reference's clamp of a cell's own surface. A compare-and-swap
// fails only where another writer's raised the word, which stays at or below the cap, so the
// loop ends after at most as many tries as the word has writers.
void addFacingSaturated(int r, int index, float value, float scale)
{
    const float octantSr = 1.5707963267948966;
    uint cap = uint(floor(octantSr * scale + 0.5));
    uint q = uint(floor(min(value, octantSr) * scale + 0.5));
    if (q == 0u)
        return;
    uint seen = parts[r].facing[index];
    for (;;) {
        if (seen >= cap)
            return;
        uint want = min(seen + q, cap);  // both below 2^31: no wrap
        uint before = atomicCompSwap(parts[r].facing[index], seen, want);
        if (before == seen)
            return;
        seen = before;
    }
}
