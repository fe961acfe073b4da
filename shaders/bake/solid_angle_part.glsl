// Solid-angle propagation: one level's sums at a receiver, as the scatter accumulates them
// (solid_angle_scatter.comp) and the composition reads them (solid_angle_compose.comp).
// F and B per octant (octant index: bit 0 x, 1 y, 2 z set where the direction toward the
// source is positive) are fixed point with scale u_acc_scale (aogpu.solid_angle.ACC_SCALE,
// chosen so no sum can overflow). D, the solid-angle-weighted direction, is a 64-bit
// fixed-point sum with 32 fraction bits, high * 2^32 + dirLow with dirLow a signed word (so a
// small addend of either sign touches the low word alone): where the directions of the
// sources nearly cancel, a small D's direction still matters, and 32-bit sums moved it by up
// to 1e-4 in D_hat * W. Integer sums are the same in any order.
struct SolidAnglePart {
    uint facing[16];  // F per octant (0-7), then B (8-15): one index picks either
    int dirLow[4];    // xyz, unused w
    int dirHigh[4];
};

// A reader's view of the same 24 words: SA_PART_UVEC4S uvec4 per receiver, F 0-3, F 4-7, B 0-3,
// B 4-7, dirLow, dirHigh. llvmpipe makes every storage-buffer load a loop over the SIMD lanes,
// so 6 vector loads cost far less than 24 scalar ones (the composition 1.4x faster).
#define SA_PART_UVEC4S 6

// D's axis from its two words: the 64-bit two's complement (high, low) of the sum, where a
// negative signed low word has borrowed 2^32 from the high word.
float directionSum(int high, int low)
{
    return float(low < 0 ? high - 1 : high) + float(uint(low)) * (1.0 / 4294967296.0);
}

// A level's result at one receiver: F per octant (f0: 0-3, f1: 4-7), B (b0, b1), D (xyz, 0).
// Named vec4s, not an array: llvmpipe keeps small arrays in scratch memory (several times
// slower here).
struct Field {
    vec4 f0, f1, b0, b1, d;
};

// One receiver's sums (6 uvec4) as floats; invScale is 1 / the F and B sums' fixed-point scale.
Field fromFixed(uvec4 f0, uvec4 f1, uvec4 b0, uvec4 b1, uvec4 lo, uvec4 hi, float invScale)
{
    ivec4 l = ivec4(lo), h = ivec4(hi);
    return Field(vec4(f0) * invScale, vec4(f1) * invScale, vec4(b0) * invScale, vec4(b1) * invScale,
                 vec4(directionSum(h.x, l.x), directionSum(h.y, l.y), directionSum(h.z, l.z), 0.0));
}
#define SA_PART(buf, c, invScale) fromFixed(buf[SA_PART_UVEC4S * (c)], buf[SA_PART_UVEC4S * (c) + 1], \
    buf[SA_PART_UVEC4S * (c) + 2], buf[SA_PART_UVEC4S * (c) + 3], buf[SA_PART_UVEC4S * (c) + 4], \
    buf[SA_PART_UVEC4S * (c) + 5], invScale)
