#version 430
// Winding number per cell: the sum of the crossings stored past it in its row (suffix sum
// over distance_winding.comp's per-row counts). One invocation per row.
layout(local_size_x = 64) in;

layout(std430, binding = 14) readonly buffer RowCounts { int rowCounts[]; };  // [z][y][nx + 1]
layout(std430, binding = 9) writeonly buffer Winding { int winding[]; };      // [z][y][x]

uniform ivec3 u_res;

void main()
{
    int row = int(gl_GlobalInvocationID.x);
    if (row >= u_res.y * u_res.z)
        return;
    int base = row * (u_res.x + 1);
    int sum = rowCounts[base + u_res.x];
    for (int x = u_res.x - 1; x >= 0; --x) {
        winding[row * u_res.x + x] = sum;
        sum += rowCounts[base + x];
    }
}
