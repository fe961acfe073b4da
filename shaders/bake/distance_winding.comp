#version 430
// Sign of the distance field: winding numbers along grid rows. One invocation per (triangle,
// row) pair (rows y = j + 0.5, z = k + 0.5 the triangle's (y, z) box holds; laid out by a
// prefix sum on the CPU like voxelize_columns.comp). If the row's line passes through the
// triangle's (y, z) projection, the triangle crosses it at x_hit and adds sign(n_x) to every
// cell whose centre lies before x_hit: one atomicAdd at the first cell past it, summed from
// the row's end by distance_winding_sum.comp. The containment test runs in double on the
// float32 vertices, where the edge functions are exact, with a symbolic tie rule (the point
// moved by (t, t^2) in (y, z), t -> 0), so a line through a shared edge or vertex of a closed
// mesh is counted by exactly one of its triangles. Mirrors aogpu/reference/distance.winding.
layout(local_size_x = 64) in;

layout(std430, binding = 12) readonly buffer WindingTriangles { vec4 windTris[]; };  // 3 per triangle, grid coords; a.w: first row j, b.w: first row k, c.w: rows along j
layout(std430, binding = 13) readonly buffer RowPairStart { uint rowPairStart[]; }; // F + 1
layout(std430, binding = 14) buffer RowCounts { int rowCounts[]; };                 // [z][y][nx + 1]

uniform ivec3 u_res;
uniform uint u_pairs;
uniform int u_triangles;

int tieSign(double e, double dy, double dz)
{
    if (e != 0.0lf) return e > 0.0lf ? 1 : -1;
    if (dz != 0.0lf) return dz > 0.0lf ? -1 : 1;
    return dy > 0.0lf ? 1 : (dy < 0.0lf ? -1 : 0);
}

void main()
{
    uint pair = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    if (pair >= u_pairs)
        return;
    int lo = 0, hi = u_triangles - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) >> 1;
        if (rowPairStart[mid] <= pair) lo = mid; else hi = mid - 1;
    }
    vec4 fa = windTris[3 * lo], fb = windTris[3 * lo + 1], fc = windTris[3 * lo + 2];
    int local = int(pair - rowPairStart[lo]);
    int rows = int(fc.w);
    int j = int(fa.w) + local % rows, k = int(fb.w) + local / rows;
    dvec3 t[3] = dvec3[3](dvec3(fa.xyz), dvec3(fb.xyz), dvec3(fc.xyz));
    double py = double(j) + 0.5lf, pz = double(k) + 0.5lf;
    double area = (t[1].y - t[0].y) * (t[2].z - t[0].z) - (t[1].z - t[0].z) * (t[2].y - t[0].y);
    if (area == 0.0lf)
        return;
    int sa = area > 0.0lf ? 1 : -1;
    double lam[3];
    for (int i = 0; i < 3; ++i) {
        dvec3 u = t[(i + 1) % 3], v = t[(i + 2) % 3];  // the edge opposite vertex i
        double dy = v.y - u.y, dz = v.z - u.z;
        double e = dy * (pz - u.z) - dz * (py - u.y);
        if (tieSign(e, dy, dz) != sa)
            return;
        lam[i] = e;
    }
    double xHit = (lam[0] * t[0].x + lam[1] * t[1].x + lam[2] * t[2].x) / area;
    int kx = int(clamp(ceil(xHit - 0.5lf), 0.0lf, double(u_res.x)));
    atomicAdd(rowCounts[(k * u_res.y + j) * (u_res.x + 1) + kx], sa);
}
