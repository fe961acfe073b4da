// Solid-angle propagation, composition "visibility-finer-own": the exact solid angle of a
// cell's own surface at its centre, which level 0 leaves out (a point kernel there would be
// singular). Each part of a triangle in a cell (the seeds' clipped polygon) is clipped again
// by the three planes through the cell's centre, one polygon per octant of directions
// (octant index: lib/conventions.glsl). Each polygon's solid angle is exact (Van Oosterom and
// Strackee, over a fan of triangles) and so is its direction integral, the vector solid angle
// 1/2 sum_i theta_i n_i over its edges (Arvo 1995). Front faces only, or every face where
// AO_TWO_SIDED, go into the volume grid's part buffer (solid_angle_part.glsl) as its nearest
// zone: F per octant saturating at OCTANT_SR, D as half the vector. Mirrors
// aogpu.reference.own_cell.own_cell_sums.
//
// Include after bake/polygon_clip.glsl, the Parts buffer `parts` with
// bake/solid_angle_part_add.glsl, and a Reach buffer `reach` (solid_angle_scatter.comp's).

uniform vec3 u_kernel_cell;     // the cell in the kernels' unit (aogpu.solid_angle.kernel_cells)
uniform float u_own_acc_scale;  // the part buffer's fixed-point scale (VISIBILITY_ACC_SCALE)
uniform ivec3 u_reach_res;      // reach blocks along x, y, z
#ifndef SA_REACH_BLOCK
#define SA_REACH_BLOCK 4   // aogpu.solid_angle.REACH_BLOCK, which the stage always passes
#endif

// The signed solid angle of triangle (a, b, c) at the origin (Van Oosterom and Strackee 1983):
// > 0 where its normal by the winding points away from the origin (a back face).
float triangleSolidAngle(vec3 a, vec3 b, vec3 c)
{
    float la = length(a), lb = length(b), lc = length(c);
    float num = dot(a, cross(b, c));
    float den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    return num == 0.0 && den == 0.0 ? 0.0 : 2.0 * atan(num, den);  // atan(0, 0) is undefined
}

// The signed solid angle of planar polygon p (corners about the origin), over its fan.
float polygonSolidAngle(Polygon p)
{
    float s = 0.0;
    if (2 < p.count) s += triangleSolidAngle(p.v0, p.v1, p.v2);
    if (3 < p.count) s += triangleSolidAngle(p.v0, p.v2, p.v3);
    if (4 < p.count) s += triangleSolidAngle(p.v0, p.v3, p.v4);
    if (5 < p.count) s += triangleSolidAngle(p.v0, p.v4, p.v5);
    if (6 < p.count) s += triangleSolidAngle(p.v0, p.v5, p.v6);
    if (7 < p.count) s += triangleSolidAngle(p.v0, p.v6, p.v7);
    if (8 < p.count) s += triangleSolidAngle(p.v0, p.v7, p.v8);
    return s;
}

// One edge's term of the vector solid angle: half the arc between the corners' directions
// along the unit normal of the plane through them and the origin.
vec3 edgeVector(vec3 p, vec3 q)
{
    vec3 u = p / max(length(p), 1e-30), v = q / max(length(q), 1e-30);
    vec3 n = cross(u, v);
    float sine = length(n);
    return sine > 0.0 ? (0.5 * atan(sine, dot(u, v)) / sine) * n : vec3(0.0);
}

// The vector solid angle of planar polygon p (at least 3 corners) at the origin, oriented
// toward the polygon (the integral of the unit direction over the solid angle it covers).
vec3 polygonVector(Polygon p)
{
    vec3 s = edgeVector(p.v0, p.v1) + edgeVector(p.v1, p.v2);
    s += edgeVector(p.v2, 3 < p.count ? p.v3 : p.v0);
    if (3 < p.count) s += edgeVector(p.v3, 4 < p.count ? p.v4 : p.v0);
    if (4 < p.count) s += edgeVector(p.v4, 5 < p.count ? p.v5 : p.v0);
    if (5 < p.count) s += edgeVector(p.v5, 6 < p.count ? p.v6 : p.v0);
    if (6 < p.count) s += edgeVector(p.v6, 7 < p.count ? p.v7 : p.v0);
    if (7 < p.count) s += edgeVector(p.v7, 8 < p.count ? p.v8 : p.v0);
    if (8 < p.count) s += edgeVector(p.v8, p.v0);
    vec3 centre = p.v0 + p.v1 + p.v2;
    centre += (3 < p.count ? p.v3 : vec3(0.0)) + (4 < p.count ? p.v4 : vec3(0.0)) + (5 < p.count ? p.v5 : vec3(0.0));
    centre += (6 < p.count ? p.v6 : vec3(0.0)) + (7 < p.count ? p.v7 : vec3(0.0)) + (8 < p.count ? p.v8 : vec3(0.0));
    return dot(s, centre) < 0.0 ? -s : s;
}

// The extremes of sgn * x[ax] over p's corners.
vec2 cornerRange(Polygon p, int ax, float sgn)
{
    float lo = p.v0[ax], hi = lo;
    lo = min(lo, p.v1[ax]); hi = max(hi, p.v1[ax]);
    lo = min(lo, p.v2[ax]); hi = max(hi, p.v2[ax]);
    if (3 < p.count) { lo = min(lo, p.v3[ax]); hi = max(hi, p.v3[ax]); }
    if (4 < p.count) { lo = min(lo, p.v4[ax]); hi = max(hi, p.v4[ax]); }
    if (5 < p.count) { lo = min(lo, p.v5[ax]); hi = max(hi, p.v5[ax]); }
    if (6 < p.count) { lo = min(lo, p.v6[ax]); hi = max(hi, p.v6[ax]); }
    if (7 < p.count) { lo = min(lo, p.v7[ax]); hi = max(hi, p.v7[ax]); }
    if (8 < p.count) { lo = min(lo, p.v8[ax]); hi = max(hi, p.v8[ax]); }
    return sgn > 0.0 ? vec2(lo, hi) : vec2(-hi, -lo);
}

// The part `poly` (grid coordinates, at least 3 corners) of triangle (a, b, c) in `cell` into
// the cell's own-surface sums, receiver index `r` of the part buffer.
void addOwnCell(ivec3 cell, int r, Polygon poly, vec3 a, vec3 b, vec3 c)
{
    vec3 centre = vec3(cell) + 0.5;
    // The part is planar, so all of it faces the centre alike, as the triangle does (from its
    // corners: a clipped polygon's first three may be nearly one point). A back face, its
    // winding's normal pointing away from the centre, adds nothing, and the octants' direction
    // integrals add up to the whole part's, one sum for D. (Scaling the axes by the kernels'
    // unit keeps the side.)
    float facing = dot(a - centre, cross(b - a, c - a));  // > 0: a back face
#if !AO_TWO_SIDED
    if (!(facing < 0.0))
        return;
#else
    if (facing == 0.0)
        return;  // the centre in the triangle's plane: seen edge on, no solid angle
#endif
    Polygon p = poly;  // about the centre, in the kernels' unit (the cell's shape)
    p.v0 = (p.v0 - centre) * u_kernel_cell; p.v1 = (p.v1 - centre) * u_kernel_cell;
    p.v2 = (p.v2 - centre) * u_kernel_cell; p.v3 = (p.v3 - centre) * u_kernel_cell;
    p.v4 = (p.v4 - centre) * u_kernel_cell; p.v5 = (p.v5 - centre) * u_kernel_cell;
    p.v6 = (p.v6 - centre) * u_kernel_cell; p.v7 = (p.v7 - centre) * u_kernel_cell;
    p.v8 = (p.v8 - centre) * u_kernel_cell;
    // The octants the polygon's box meets, and per axis whether it straddles the centre's plane:
    // the loop visits only those octants, and clips only where the polygon straddles, so a
    // SIMD group pays for its lanes' most octants, not 8 (most of a fine mesh's parts lie in one).
    uint sides[3];  // bit 0: some corner at x[ax] < 0, bit 1: some at x[ax] > 0
    bvec3 straddles;
    for (int ax = 0; ax < 3; ++ax) {
        vec2 range = cornerRange(p, ax, 1.0);
        sides[ax] = (range.x < 0.0 ? 1u : 0u) | (range.y > 0.0 ? 2u : 0u);
        straddles[ax] = sides[ax] == 3u;
    }
    uint octants = 0u;
    for (int o = 0; o < 8; ++o) {
        bool meets = ((sides[0] >> uint(o & 1)) & (sides[1] >> uint((o >> 1) & 1)) & (sides[2] >> uint(o >> 2)) & 1u) != 0u;
        octants |= meets ? 1u << uint(o) : 0u;
    }
    for (uint left = octants; left != 0u; left &= left - 1u) {
        int o = findLSB(left);
        Polygon q = p;
        for (int ax = 0; ax < 3; ++ax) {
            if (straddles[ax])  // (a polygon wholly on the octant's side stays as it is)
                q = clipped(q, ax, 0.0, ((o >> ax) & 1) != 0 ? 1.0 : -1.0, true);
        }
        if (q.count >= 3)
            addFacingSaturated(r, o, abs(polygonSolidAngle(q)), u_own_acc_scale);
    }
    vec3 toward = 0.5 * polygonVector(p);  // a source adds (F + B) / 2 along its direction
    addDirection(r, 0, toward.x);
    addDirection(r, 1, toward.y);
    addDirection(r, 2, toward.z);
    ivec3 block = cell / SA_REACH_BLOCK;  // the cap passes and the last composition read these sums
    atomicOr(reach[(block.z * u_reach_res.y + block.y) * u_reach_res.x + block.x], 2u);
}
