// How a cell combines the swept occlusion a, b, c of its three upstream neighbours.
// Chosen at compile time with AO_COMBINE (mirrors aogpu.reference.sweep.COMBINE_FUNCTIONS).
#define AO_COMBINE_WILLMOTT 0   // (a + b + c - abc) / 3: Willmott 2013
#define AO_COMBINE_AVERAGE 1    // (a + b + c) / 3: the plain average
#define AO_COMBINE_MAX 2        // max(a, b, c): an upper bound, for comparison
#define AO_COMBINE_BLEND 3      // (a + b + c - abc / 4) / 3: Willmott's product term at a quarter
                                // weight, between Willmott (1) and the average (0); see BENCHMARKS.md
#define AO_COMBINE_SCALED 4     // (a + b + c - lambda * abc) / 3 with lambda = min(1, 16 / N) set by
                                // the host (aogpu.grid.combine_lambda): the product term, which makes
                                // occlusion decay behind occluders, scaled by the cell size so the
                                // decay is the same per world distance at every resolution

#ifndef AO_COMBINE
#define AO_COMBINE AO_COMBINE_WILLMOTT
#endif

#if AO_COMBINE == AO_COMBINE_SCALED
uniform float u_combine_lambda;
#endif

float aoCombine(float a, float b, float c)
{
#if AO_COMBINE == AO_COMBINE_WILLMOTT
    return (a + b + c - a * b * c) * (1.0 / 3.0);
#elif AO_COMBINE == AO_COMBINE_AVERAGE
    return (a + b + c) * (1.0 / 3.0);
#elif AO_COMBINE == AO_COMBINE_MAX
    return max(a, max(b, c));
#elif AO_COMBINE == AO_COMBINE_BLEND
    return (a + b + c - 0.25 * a * b * c) * (1.0 / 3.0);
#elif AO_COMBINE == AO_COMBINE_SCALED
    return (a + b + c - u_combine_lambda * a * b * c) * (1.0 / 3.0);
#else
#error "unknown AO_COMBINE"
#endif
}
