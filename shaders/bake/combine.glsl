// How a cell combines the swept occlusion a, b, c of its three upstream neighbours.
// Chosen at compile time with AO_COMBINE (mirrors aogpu.reference.sweep.COMBINE_FUNCTIONS).
#define AO_COMBINE_WILLMOTT 0   // (a + b + c - abc) / 3: Willmott 2013
#define AO_COMBINE_AVERAGE 1    // (a + b + c) / 3: the plain average
#define AO_COMBINE_MAX 2        // max(a, b, c): an upper bound, for comparison

#ifndef AO_COMBINE
#define AO_COMBINE AO_COMBINE_WILLMOTT
#endif

float aoCombine(float a, float b, float c)
{
#if AO_COMBINE == AO_COMBINE_WILLMOTT
    return (a + b + c - a * b * c) * (1.0 / 3.0);
#elif AO_COMBINE == AO_COMBINE_AVERAGE
    return (a + b + c) * (1.0 / 3.0);
#elif AO_COMBINE == AO_COMBINE_MAX
    return max(a, max(b, c));
#else
#error "unknown AO_COMBINE"
#endif
}
