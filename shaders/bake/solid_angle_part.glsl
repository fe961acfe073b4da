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
