#version 430
// Conservative voxelisation (raster path), step 1: project each triangle along its dominant axis and emit
// the quad of every pixel (grid column) its closed box touches. The fragment shader then
// runs the exact triangle/box test, so the quad only has to be a superset.
#include "bake/voxelize_common.glsl"

layout(triangles) in;
layout(triangle_strip, max_vertices = 4) out;

in vec3 v_grid[];

layout(std430, binding = 2) readonly buffer Normals { float normals[]; };  // unit, mesh space

uniform float u_plane_size;  // framebuffer side, in pixels

flat out vec3 g_a;
flat out vec3 g_b;
flat out vec3 g_c;
flat out int g_axis;
flat out vec4 g_seed_lo;  // seeds of octants 0..3
flat out vec4 g_seed_hi;  // seeds of octants 4..7

vec3 s_a, s_b, s_c;
int s_axis;
vec4 s_seed_lo, s_seed_hi;

// Outputs are undefined after EmitVertex, so every corner writes all of them again.
void emitCorner(vec2 uv)
{
    g_a = s_a; g_b = s_b; g_c = s_c; g_axis = s_axis;
    g_seed_lo = s_seed_lo; g_seed_hi = s_seed_hi;
    gl_Position = vec4(uv / u_plane_size * 2.0 - 1.0, 0.0, 1.0);
    EmitVertex();
}

void main()
{
    vec3 a = v_grid[0], b = v_grid[1], c = v_grid[2];
    vec3 an = abs(cross(b - a, c - a));
    int axis = (an.x >= an.y && an.x >= an.z) ? 0 : (an.y >= an.z ? 1 : 2);

    int t = gl_PrimitiveIDIn;
    vec3 n = vec3(normals[3 * t], normals[3 * t + 1], normals[3 * t + 2]);
    float seeds[8];
    octantSeeds(n, seeds);

    vec2 pa = projectToPlane(a, axis), pb = projectToPlane(b, axis), pc = projectToPlane(c, axis);
    vec2 lo = ceil(min(pa, min(pb, pc))) - 1.0;
    vec2 hi = floor(max(pa, max(pb, pc))) + 1.0;
    vec2 planeRes = vec2(projectToPlane(vec3(u_res), axis));
    lo = max(lo, vec2(0.0));
    hi = min(hi, planeRes);
    if (any(greaterThanEqual(lo, hi)))
        return;

    s_a = a; s_b = b; s_c = c; s_axis = axis;
    s_seed_lo = vec4(seeds[0], seeds[1], seeds[2], seeds[3]);
    s_seed_hi = vec4(seeds[4], seeds[5], seeds[6], seeds[7]);
    emitCorner(vec2(lo.x, lo.y));
    emitCorner(vec2(hi.x, lo.y));
    emitCorner(vec2(lo.x, hi.y));
    emitCorner(vec2(hi.x, hi.y));
    EndPrimitive();
}
