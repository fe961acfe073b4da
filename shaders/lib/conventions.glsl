// aogpu conventions, mirrored from aogpu/grid.py (a test checks that both agree).
//   Octant o in 0..7 has sign vector s_o: bit 0 -> x, bit 1 -> y, bit 2 -> z; a set bit is +1.
//   Octant o's sweep travels along +s_o, carrying occlusion from occluders on the -s_o side.
//   A stored direction points from the receiver toward the occluders.
//   Texel (i, j, k) of a volume covers cell x = i, y = j, z = k; numpy arrays are [z, y, x].
//   Values are occlusion (0 = open sky, 1 = fully blocked), never visibility.
#ifndef AOGPU_CONVENTIONS_GLSL
#define AOGPU_CONVENTIONS_GLSL

vec3 aoOctantSign(int o)
{
    return vec3((o & 1) != 0 ? 1.0 : -1.0,
                (o & 2) != 0 ? 1.0 : -1.0,
                (o & 4) != 0 ? 1.0 : -1.0);
}

// Below this length (in swept-value units) the summed octant direction D is scaled down
// linearly instead of normalised, so the stored direction is continuous and never NaN.
#define AO_DIRECTION_EPSILON 1e-4

#endif
