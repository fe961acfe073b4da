// Shared by the voxelisation stages: the dominant-axis projection and an exact, closed
// triangle/box overlap test (separating axes, Akenine-Moeller 2001). Closed means a
// triangle that only touches a cell's boundary counts as overlapping it, so a face lying
// exactly on a cell plane covers the cells on both sides. aogpu/reference/voxelize.py
// implements the same test in float64.
#include "lib/conventions.glsl"

uniform ivec3 u_res;  // (nx, ny, nz)

// Axis 0 (x dominant) -> (y, z); axis 1 -> (z, x); axis 2 -> (x, y).
vec2 projectToPlane(vec3 p, int axis)
{
    return axis == 0 ? p.yz : (axis == 1 ? p.zx : p.xy);
}

ivec3 cellFromPlane(ivec2 uv, int w, int axis)
{
    return axis == 0 ? ivec3(w, uv.x, uv.y) : (axis == 1 ? ivec3(uv.y, w, uv.x) : ivec3(uv.x, uv.y, w));
}

bool axisSeparates(vec3 axisDir, vec3 v0, vec3 v1, vec3 v2, float halfSize)
{
    float p0 = dot(axisDir, v0), p1 = dot(axisDir, v1), p2 = dot(axisDir, v2);
    float r = halfSize * (abs(axisDir.x) + abs(axisDir.y) + abs(axisDir.z));
    return min(p0, min(p1, p2)) > r || max(p0, max(p1, p2)) < -r;
}

// Does triangle (a, b, c) meet the closed cube of half-size h centred at `center`?
bool triangleTouchesBox(vec3 center, float h, vec3 a, vec3 b, vec3 c)
{
    vec3 v0 = a - center, v1 = b - center, v2 = c - center;
    vec3 lo = min(v0, min(v1, v2)), hi = max(v0, max(v1, v2));
    if (any(greaterThan(lo, vec3(h))) || any(lessThan(hi, vec3(-h))))
        return false;
    vec3 e0 = v1 - v0, e1 = v2 - v1, e2 = v0 - v2;
    vec3 n = cross(e0, -e2);
    float r = h * (abs(n.x) + abs(n.y) + abs(n.z));
    if (abs(dot(n, v0)) > r)
        return false;
    for (int i = 0; i < 3; ++i) {
        vec3 unit = vec3(i == 0 ? 1.0 : 0.0, i == 1 ? 1.0 : 0.0, i == 2 ? 1.0 : 0.0);
        if (axisSeparates(cross(unit, e0), v0, v1, v2, h)) return false;
        if (axisSeparates(cross(unit, e1), v0, v1, v2, h)) return false;
        if (axisSeparates(cross(unit, e2), v0, v1, v2, h)) return false;
    }
    return true;
}
