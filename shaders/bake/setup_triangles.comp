#version 430
// Triangle setup of the columns voxeliser on the GPU (aogpu.voxelize.upload, setup "gpu"):
// per triangle, the record voxelize_columns.comp reads and its number of (triangle, grid
// column) pairs, from the raw vertex, index and normal buffers. Mirrors the host setup,
// aogpu.voxelize.column_pairs: the projection axis is the largest component of the normal
// scaled by the cell size (ties to the lower axis), and the columns are those the closed
// box of the triangle touches in that plane, clipped to the grid.
#include "bake/voxelize_common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Vertices { float verts[]; };   // (V, 3), grid coordinates
layout(std430, binding = 1) readonly buffer Faces { uint faces[]; };       // (F, 3)
layout(std430, binding = 2) readonly buffer Normals { float normals[]; };  // (F, 3), unit, mesh space
layout(std430, binding = 3) writeonly buffer Triangles { Triangle tris[]; };
layout(std430, binding = 4) writeonly buffer Counts { uint counts[]; };    // F + 1: pairs, then 0

uniform uint u_faces;
uniform vec3 u_cell;  // cell size, mesh units

vec3 vertexAt(uint i)
{
    return vec3(verts[3u * i], verts[3u * i + 1u], verts[3u * i + 2u]);
}

void main()
{
    uint f = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (f > u_faces)
        return;
    if (f == u_faces) {  // the scan's extra element: pair_start[F] becomes the total
        counts[f] = 0u;
        return;
    }
    vec3 a = vertexAt(faces[3u * f]), b = vertexAt(faces[3u * f + 1u]), c = vertexAt(faces[3u * f + 2u]);
    vec3 n = vec3(normals[3u * f], normals[3u * f + 1u], normals[3u * f + 2u]);
    vec3 an = abs(n * u_cell);
    int axis = (an.x >= an.y && an.x >= an.z) ? 0 : (an.y >= an.z ? 1 : 2);
    vec2 lo = projectToPlane(min(a, min(b, c)), axis);
    vec2 hi = projectToPlane(max(a, max(b, c)), axis);
    ivec2 planeRes = ivec2(projectToPlane(vec3(u_res), axis));
    // The closed rule of aogpu.voxelize.touch_range: columns ceil(lo) - 1 .. floor(hi).
    ivec2 first = max(ivec2(ceil(lo)) - 1, ivec2(0));
    ivec2 count = max(min(ivec2(floor(hi)) + 1, planeRes) - first, ivec2(0));
    tris[f] = Triangle(vec4(a, float(axis)), vec4(b, float(first.x)), vec4(c, float(first.y)),
                       vec4(n, float(count.x)));
    counts[f] = uint(count.x) * uint(count.y);
}
