#version 430
// Distance field, resolve: per cell, the nearest of the 8 octants' nearest occupied cells
// (the Euclidean distance transform of the occupancy), and of their seed triangles the one
// nearest the cell centre (the first estimate of the distance to the surface).
#include "bake/distance_common.glsl"

#include "bake/cell_group.glsl"
#include "bake/octant_texels.glsl"

layout(r32i, binding = 1) readonly uniform iimage3D u_nearest;                  // octant texels, packed
layout(r32ui, binding = 3) readonly uniform uimage3D u_seed_triangles;          // distance_occupancy.comp
layout(std430, binding = 6) writeonly buffer NearestCell { int nearestCell[]; };
layout(r32ui, binding = 4) writeonly uniform uimage3D u_best_triangles;         // read by distance_refine.comp

uniform ivec3 u_res;

void main()
{
    ivec3 p = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(p, u_res)))
        return;
    int self = indexOfCell(p, u_res);
    vec3 centre = (vec3(p) + 0.5) * u_metric;
    int best = -1;
    float bestCost = 1.0 / 0.0;
    TriangleSet seeds = NO_TRIANGLES;
    for (int o = 0; o < 8; ++o) {
        int q = imageLoad(u_nearest, octantTexel(o, p)).x;
        if (q < 0)
            continue;
        ivec3 qc = unpackCell(q);
        float cost = offsetCost(qc - p);
        if (cost < bestCost) {
            best = q;
            bestCost = cost;
        }
        // none cannot happen (the seed pass meets the covered cells); the set drops it
        addTriangle(seeds, imageLoad(u_seed_triangles, qc).x);
    }
    uint bestTri = 0xFFFFFFFFu;
    float bestDistance = 1.0 / 0.0;
    for (int k = 0; k < seeds.count; ++k) {
        uint t = triangleAt(seeds, k);
        MetricTriangle m = metricTriangle(t);
        float d = pointTriangleDistance(centre, m.a.xyz, m.b.xyz, m.c.xyz);
        if (d < bestDistance) {
            bestDistance = d;
            bestTri = t;
        }
    }
    nearestCell[self] = best;  // packed
    imageStore(u_best_triangles, p, uvec4(bestTri));
}
