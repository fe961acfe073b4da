// Shared by the distance propagation layouts (distance_sweep_rows.comp, _planes.comp):
// Danielsson's vector propagation in the occlusion sweep's wavefront order. In octant o's
// flipped frame every cell takes, among itself (if occupied) and its 3 upstream neighbours
// (one step against s_o on each axis, as in the occlusion sweep), the candidate nearest
// occupied cell nearest to its own centre; candidates are tried in a fixed order and only a
// strictly smaller cost wins, as in aogpu/reference/distance.py, so the two agree exactly.
// The nearest cells are an octant image (aogpu/gl/octants.py), as the occlusion sweep's values
// are: on llvmpipe storage-buffer accesses loop over the SIMD lanes, image accesses do not.
#include "lib/conventions.glsl"
#include "bake/distance_common.glsl"
#include "bake/octant_texels.glsl"

layout(r8ui, binding = 2) readonly uniform uimage3D u_occupied;           // distance_occupancy.comp
layout(r32i, binding = 1) coherent uniform iimage3D u_nearest;            // octant texels, packCell or -1

uniform ivec3 u_res;  // (nx, ny, nz)
// The flipped frame, and the occupied box: a cell before firstCell on any axis has no
// occupied cell upstream, so its nearest stays the -1 the image was cleared to, uncomputed.
#include "bake/sweep_frame.glsl"

// Candidate `cand` (packCell, or -1 for none) for cell p: kept if strictly nearer.
void tryCandidate(int cand, ivec3 p, inout int best, inout float bestCost)
{
    if (cand >= 0) {
        float cost = offsetCost(unpackCell(cand) - p);
        if (cost < bestCost) { best = cand; bestCost = cost; }
    }
}

// The nearest cell of the neighbour one step `st` (flipped frame) against the sweep, or -1
// outside the grid.
int upstream(int o, ivec3 s, ivec3 p, ivec3 f, ivec3 st)
{
    return all(greaterThanEqual(f, st)) ? imageLoad(u_nearest, octantTexel(o, p - st * s)).x : -1;
}

// Propagate cell p (grid frame) of octant o, f its flipped coordinates, s the octant sign;
// upstreamX is the x neighbour's nearest cell (-1 where f.x is 0), which a row walker holds
// from its last cell and a per-cell layout loads. Candidates in the order of
// aogpu.reference.distance.UPSTREAM: x, y, z. Returns the cell's nearest (packed, or -1).
int propagateCell(int o, ivec3 s, ivec3 p, ivec3 f, int upstreamX)
{
    int best = imageLoad(u_occupied, p).x != 0u ? packCell(p) : -1;
    float bestCost = best >= 0 ? 0.0 : 1.0 / 0.0;
    tryCandidate(upstreamX, p, best, bestCost);
    tryCandidate(upstream(o, s, p, f, ivec3(0, 1, 0)), p, best, bestCost);
    tryCandidate(upstream(o, s, p, f, ivec3(0, 0, 1)), p, best, bestCost);
    imageStore(u_nearest, octantTexel(o, p), ivec4(best));
    return best;
}
