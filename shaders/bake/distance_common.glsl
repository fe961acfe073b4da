// Shared by the distance-field passes (aogpu/distance.py; numpy mirror aogpu/reference/
// distance.py). Distances are measured in "metric" units: grid coordinates scaled per axis
// by cell_size / min(cell_size), so one unit is the smallest cell edge and the field is
// Euclidean in the mesh's own units even for non-cubic cells.
#ifndef AOGPU_DISTANCE_COMMON_GLSL
#define AOGPU_DISTANCE_COMMON_GLSL

uniform vec3 u_metric;  // cell_size / min(cell_size), per axis

// Squared metric length of an integer cell offset, (w.x dx dx + w.y dy dy) + w.z dz dz with
// w = u_metric^2 given as u_metric_weights. `precise` forbids fused multiply-adds, so the
// float32 result is the one numpy computes and ties between candidates break alike.
uniform vec3 u_metric_weights;
float offsetCost(ivec3 d)
{
    precise vec3 f = vec3(d);
    precise float c = u_metric_weights.x * f.x * f.x + u_metric_weights.y * f.y * f.y;
    precise float r = c + u_metric_weights.z * f.z * f.z;
    return r;
}

// A cell packed into one word, x | y << 11 | z << 22 (aogpu.distance.pack_cells): shifts
// instead of the divisions a flat index needs, which llvmpipe runs lane by lane. -1 (all
// bits set) is "none"; it would be cell (2047, 2047, 1023), beyond any grid this allows.
int packCell(ivec3 c) { return c.x | (c.y << 11) | (c.z << 22); }
ivec3 unpackCell(int v) { return ivec3(v & 0x7FF, (v >> 11) & 0x7FF, (v >> 22) & 0x3FF); }

int indexOfCell(ivec3 c, ivec3 res)
{
    return (c.z * res.y + c.y) * res.x + c.x;
}

float segmentDistance2(vec3 p, vec3 u, vec3 v)
{
    vec3 e = v - u;
    float ee = dot(e, e);
    float t = ee > 0.0 ? clamp(dot(p - u, e) / ee, 0.0, 1.0) : 0.0;
    vec3 d = p - (u + t * e);
    return dot(d, d);
}

// Exact distance from p to triangle (a, b, c): inside the prism over the triangle the plane
// distance, else the nearest edge (also for a triangle of zero area).
float pointTriangleDistance(vec3 p, vec3 a, vec3 b, vec3 c)
{
    vec3 n = cross(b - a, c - a);
    float nn = dot(n, n);
    if (nn > 0.0 && dot(cross(b - a, p - a), n) >= 0.0 && dot(cross(c - b, p - b), n) >= 0.0
        && dot(cross(a - c, p - c), n) >= 0.0)
        return abs(dot(p - a, n)) / sqrt(nn);
    float d = min(segmentDistance2(p, a, b), min(segmentDistance2(p, b, c), segmentDistance2(p, c, a)));
    return sqrt(d);
}

// Up to 8 distinct triangle ids in the order first added, in named registers (llvmpipe keeps
// an array that each lane indexes in scratch memory). The passes that try several cells'
// triangles collect them here and measure each once: llvmpipe runs a branch for a whole SIMD
// row if any lane takes it, so skipping a repeat lane by lane saved nothing while a row's
// lanes met 8 distinct triangles between them. Trying them in the order first met, with the
// strict "nearer" test, picks what trying every one did: a repeat is never strictly nearer
// than the best so far.
struct TriangleSet {
    uint t0, t1, t2, t3, t4, t5, t6, t7;
    int count;
};

const TriangleSet NO_TRIANGLES = TriangleSet(0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu,
                                             0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu, 0);

void addTriangle(inout TriangleSet s, uint t)
{
    bool seen = t == s.t0 || t == s.t1 || t == s.t2 || t == s.t3 || t == s.t4 || t == s.t5
                || t == s.t6 || t == s.t7;  // unused slots hold "none", which is never added
    if (t == 0xFFFFFFFFu || seen)
        return;
    int k = s.count;
    s.t0 = k == 0 ? t : s.t0;
    s.t1 = k == 1 ? t : s.t1;
    s.t2 = k == 2 ? t : s.t2;
    s.t3 = k == 3 ? t : s.t3;
    s.t4 = k == 4 ? t : s.t4;
    s.t5 = k == 5 ? t : s.t5;
    s.t6 = k == 6 ? t : s.t6;
    s.t7 = k == 7 ? t : s.t7;
    s.count = k + 1;
}

uint triangleAt(TriangleSet s, int k)
{
    return k == 0 ? s.t0 : k == 1 ? s.t1 : k == 2 ? s.t2 : k == 3 ? s.t3
         : k == 4 ? s.t4 : k == 5 ? s.t5 : k == 6 ? s.t6 : s.t7;
}

// Triangles in metric units: three vec4 corners (w unused) per triangle.
struct MetricTriangle { vec4 a; vec4 b; vec4 c; };

// They are texels of an RGBA32F texture, 3 a triangle and METRIC_TRIANGLES_PER_ROW triangles a
// row (aogpu.distance.upload_distance), bound to texture unit 0: texel fetches, where
// storage-buffer loads run lane by lane on llvmpipe.
#define METRIC_TRIANGLES_PER_ROW 2048
layout(binding = 0) uniform sampler2D u_metric_triangles;

MetricTriangle metricTriangle(uint t)
{
    ivec2 at = ivec2(3 * int(t % uint(METRIC_TRIANGLES_PER_ROW)), int(t / uint(METRIC_TRIANGLES_PER_ROW)));
    return MetricTriangle(texelFetch(u_metric_triangles, at, 0), texelFetch(u_metric_triangles, at + ivec2(1, 0), 0),
                          texelFetch(u_metric_triangles, at + ivec2(2, 0), 0));
}

#endif
