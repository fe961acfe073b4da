#version 430
// Distance field, refine: each cell also tries the best triangles of its 6 face neighbours
// (one exchange of Danielsson's "closest feature", with exact distances), then stores the
// distance in mesh units, negative inside when the mesh is closed (winding number != 0).
#include "bake/distance_common.glsl"

#include "bake/cell_group.glsl"

layout(r32ui, binding = 4) readonly uniform uimage3D u_best_triangles;   // distance_resolve.comp's
layout(std430, binding = 9) readonly buffer Winding { int winding[]; };
layout(std430, binding = 10) writeonly buffer Distance { float distanceOut[]; };
layout(std430, binding = 11) writeonly buffer RefinedTriangle { uint refinedTriangle[]; };

uniform ivec3 u_res;
uniform float u_unit;   // the smallest cell edge in mesh units
uniform int u_signed;   // 1: the mesh is closed, the sign comes from the winding number

void main()
{
    ivec3 p = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(p, u_res)))
        return;
    vec3 centre = (vec3(p) + 0.5) * u_metric;
    // aogpu.reference.distance.REFINE_CELLS: the cell itself, then -x, +x, -y, +y, -z, +z.
    const ivec3 cells[7] = ivec3[7](ivec3(0), ivec3(-1, 0, 0), ivec3(1, 0, 0), ivec3(0, -1, 0),
                                    ivec3(0, 1, 0), ivec3(0, 0, -1), ivec3(0, 0, 1));
    TriangleSet tried = NO_TRIANGLES;
    for (int i = 0; i < 7; ++i) {
        ivec3 n = p + cells[i];
        if (any(lessThan(n, ivec3(0))) || any(greaterThanEqual(n, u_res)))
            continue;
        addTriangle(tried, imageLoad(u_best_triangles, n).x);
    }
    float best = 1.0 / 0.0;
    uint bestTri = 0xFFFFFFFFu;
    for (int k = 0; k < tried.count; ++k) {
        uint t = triangleAt(tried, k);
        MetricTriangle m = metricTriangle(t);
        float d = pointTriangleDistance(centre, m.a.xyz, m.b.xyz, m.c.xyz);
        if (d < best) {
            best = d;
            bestTri = t;
        }
    }
    int self = indexOfCell(p, u_res);
    float value = best * u_unit;
    if (u_signed != 0 && winding[self] != 0)
        value = -value;
    distanceOut[self] = value;
    refinedTriangle[self] = bestTri;
}
