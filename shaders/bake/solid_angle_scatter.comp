#version 430
// Solid-angle propagation: one level's sources scattered to their receivers. Each non-empty
// source cell (the level's list, solid_angle_pool.comp) adds, to every receiver within the
// level's reach (the ball within FAR of its centroid; at the top level every receiver, by an
// offset table, aogpu.solid_angle.top_offsets), the solid angle of its surface facing that
// receiver (F) and facing away (B), in the octant of the direction toward it, weighted by the
// level's distance band; and D, the solid-angle-weighted direction. Receivers are the cells
// of the same level (u_ratio 1) or of the level below (u_ratio 2; the visibility's levels >= 2:
// two levels below, u_ratio 4). Sums are fixed-point
// integer atomics (solid_angle_part.glsl), so their order does not change them. Mirrors
// aogpu.reference.propagate.level_sum, which gathers the same (receiver, source) pairs.
// SA_VISIBILITY 1 (the "visibility-finer" composition, aogpu.reference.propagate_visibility's
// source_pairs): only the sources in one fade of the band (u_fade), the kernel widened by each
// pooled source's positional variance, and each pair weighed by its visibility past the nearer
// zones' cap at the receiver (u_cap, solid_angle_cap.comp).
#include "lib/conventions.glsl"
#include "bake/solid_angle_part.glsl"
#ifndef SA_REACH_BLOCK
#define SA_REACH_BLOCK 4   // aogpu.solid_angle.REACH_BLOCK, which the stage always passes
#endif
#include "bake/solid_angle_level.glsl"

layout(local_size_x = 64) in;

#ifndef SA_KIND
#define SA_KIND 0   // 0 first, 1 middle, 2 top: aogpu.solid_angle.band_weight
#endif

#ifndef SA_FIXED_SOURCES
#define SA_FIXED_SOURCES 0   // level 0: the seeds' fixed-point sums
#endif
layout(std430, binding = 0) readonly buffer Level { vec4 src[]; };   // [cell][4]
layout(std430, binding = 4) readonly buffer Sums { uvec4 sums[]; };   // [cell][SA_SUMS_UVEC4S]
layout(std430, binding = 1) readonly buffer Offsets { ivec4 offsets[]; };
layout(std430, binding = 2) buffer Parts { SolidAnglePart parts[]; };  // [receiver]
#include "bake/solid_angle_part_add.glsl"
layout(std430, binding = 3) readonly buffer Sources { uint n_sources; uint sources[]; };
// Per block of SA_REACH_BLOCK^3 receivers, the bits of the levels whose sources may reach a
// receiver there (the box around each source's ball, so a superset): the composition reads
// no sums where none can be (solid_angle_compose.comp).
layout(std430, binding = 5) buffer Reach { uint reach[]; };

uniform ivec3 u_src_res;
uniform ivec3 u_rec_res;
uniform int u_ratio;
uniform int u_offsets;
uniform int u_chunk;
uniform float u_span;    // receiver cells: ratio * FAR and a margin
uniform vec3 u_cell;     // source cell size, the kernels' unit (aogpu.solid_angle.kernel_cells)
uniform vec3 u_face0;    // level-0 face areas (yz, xz, xy)
uniform float u_near;
uniform float u_far;
uniform float u_reg;
uniform float u_acc_scale;
uniform float u_inv_fixed_scale;
uniform uint u_reach_bit;   // 0: this level's reach is not recorded
uniform ivec3 u_reach_res;  // blocks along x, y, z
#ifndef SA_VISIBILITY
#define SA_VISIBILITY 0
#endif
#if SA_VISIBILITY
uniform int u_fade;               // 1: the band's inner fade (rho < NEAR), 2: its outer, 0: whole
uniform float u_variance_weight;  // aogpu.solid_angle.VARIANCE_WEIGHT
uniform bool u_hidden;            // false for the nearest zone, which nothing hides
// Per receiver, the nearer zones' cap: (fullness * D_hat, cos of its edge's angle).
uniform sampler3D u_cap;
#endif
#define SA_TIE 1e-3
#define SA_OCTANT_SR 1.5707963267948966

float phi(float t)
{
    float x = clamp((u_far - t) / (u_far - u_near), 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

float bandWeight(float rho)
{
#if SA_KIND == 0
    return phi(rho);
#elif SA_KIND == 1
    return phi(rho) - phi(2.0 * rho);
#else
    return 1.0 - phi(2.0 * rho);
#endif
}

int fixedPoint(float value)
{
    return int(floor(value * u_acc_scale + 0.5));  // round half up: the same on every driver
}

#if SA_VISIBILITY
// A source toward w (the kernels' unit) past the nearer zones' cap: 1 - fullness inside the cap, 1
// outside (aogpu.reference.propagate_visibility.visibility). A zero fullness passes all.
float visibility(vec3 w, vec4 cap)
{
    float fullness = length(cap.xyz);
    return dot(w, cap.xyz) >= cap.w * fullness * length(w) ? 1.0 - fullness : 1.0;
}
#endif

// Source j (centroid `at` in the cell, source cells; its area vector and tensor in `source`)
// onto receiver r; `spread` widens the kernel's regulariser (the kernels' unit, squared).
void addPair(ivec3 j, ivec3 r, vec3 at, LevelCell source, vec3 face, float spread)
{
    ivec3 o = r - u_ratio * j;
    // Toward the source from the receiver's centre, (o + 0.5) / ratio source cells from j.
    vec3 offset = at - (vec3(o) + 0.5) / float(u_ratio);
    float rho = length(offset);
    float weight = bandWeight(rho);
#if SA_VISIBILITY
    if (u_fade != 0 && (rho < u_near) != (u_fade == 1))
        return;
#endif
    if (weight == 0.0)
        return;
    vec3 w = offset * u_cell;
    float r2 = dot(w, w);
    vec3 q = vec3(r2) + u_reg * u_face0 + spread;
    vec3 den = q * sqrt(q);
    // The net area's projection, and the absolute one the tensor bounds, sqrt(S u^T T u) with
    // u = face * w, seen through the regularised kernel (den averaged over the axes: the
    // cells are near-cubic); never below the net. Front and back share what is not net.
    float net = dot(face * w / den, source.p.xyz);
    vec3 u = face * w;
    vec3 tDiag = source.n.xyz, tOff = source.t.xyz;
    float quad = dot(tDiag, u * u) + 2.0 * (tOff.x * u.x * u.y + tOff.y * u.x * u.z + tOff.z * u.y * u.z);
    float absolute = max(sqrt(max(source.n.w * quad, 0.0)) / ((den.x + den.y + den.z) * (1.0 / 3.0)), abs(net));
    float f = min(0.5 * (absolute - net) * weight, SA_OCTANT_SR);
    float b = min(0.5 * (absolute + net) * weight, SA_OCTANT_SR);
#if SA_VISIBILITY
    if (u_hidden) {
        float seen = visibility(w, texelFetch(u_cap, r, 0));
        f *= seen;
        b *= seen;
    }
#endif
    int rec = (r.z * u_rec_res.y + r.y) * u_rec_res.x + r.x;
    // The octant of the direction toward the source (bit set where that component is
    // positive). A source on an octant's boundary plane (within SA_TIE cells: symmetric
    // scenes put many there, and float rounding must not pick the side) is shared
    // equally by the 2^ties octants that meet there, each taking 2^-ties of it (exact). One
    // loop over those octants serves both cases: llvmpipe runs a branch for a whole SIMD row
    // if any lane takes it, so a separate tie branch cost every row its 8-octant loop.
    bvec3 tie = lessThan(abs(offset), vec3(SA_TIE));
    ivec3 bit = ivec3(greaterThan(w, vec3(0.0)));
    int tied = int(tie.x) + 2 * int(tie.y) + 4 * int(tie.z);
    int home = (bit.x + 2 * bit.y + 4 * bit.z) & ~tied;
    int ties = int(tie.x) + int(tie.y) + int(tie.z);
    float share = ties == 0 ? 1.0 : (ties == 1 ? 0.5 : (ties == 2 ? 0.25 : 0.125));
    int qf = fixedPoint(f * share), qb = fixedPoint(b * share);
    // Most sources show the receiver one side only (F or B is 0): one atomic at the index of
    // the side that is not, and a second only where both are (two-sided content in a cell),
    // so a SIMD row pays one atomic where its lanes' sides differ, not two.
    bool both = qf != 0 && qb != 0;
    int side = qf != 0 ? 0 : 8;
    uint first = uint(qf != 0 ? qf : qb);
    for (int sub = tied;; sub = (sub - 1) & tied) {  // every subset of the tied axes
        int oct = home | sub;
        if (first != 0u)
            atomicAdd(parts[rec].facing[side + oct], first);
        if (both)
            atomicAdd(parts[rec].facing[8 + oct], uint(qb));
        if (sub == 0)
            break;
    }
#if SA_VISIBILITY
    // D of the F and B the sums hold (rounded to fixed point, on each of the 2^ties octants):
    // the cap's mean resultant |D| / sum((F + B) / 2) (solid_angle_cap.comp) then stays exact
    // where one source makes it 1. From the unrounded f and b, the rounding of a small F and
    // B moved it by 1e-3 there, and the cap's solid angle by 4 pi times that.
    float held = 0.5 * float((qf + qb) << ties) / u_acc_scale;
#else
    float held = 0.5 * (f + b);
#endif
    vec3 d = w * (held * inversesqrt(max(r2, 1e-30)));  // w = 0: k = 0, nothing
    addDirection(rec, 0, d.x);
    addDirection(rec, 1, d.y);
    addDirection(rec, 2, d.z);
}

void main()
{
    uint index = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * 64u + gl_LocalInvocationIndex;
    if (index >= n_sources)
        return;
    int cell = int(sources[index]);
    ivec3 j = ivec3(cell % u_src_res.x, (cell / u_src_res.x) % u_src_res.y, cell / (u_src_res.x * u_src_res.y));
#if SA_FIXED_SOURCES
    LevelCell source = SA_FIXED_CELL(sums, cell, u_inv_fixed_scale);
#else
    LevelCell source = SA_FLOAT_CELL(src, cell);
#endif
    vec3 at = source.m.xyz / source.p.w;   // centroid in the source cell, source cells
    vec3 face = vec3(u_cell.y * u_cell.z, u_cell.x * u_cell.z, u_cell.x * u_cell.y);
    float spread = 0.0;  // level 0's surface counts at its centroid (solid_angle_pool.comp)
#if SA_VISIBILITY && !SA_FIXED_SOURCES
    // The variance of the surface's positions (the trace, the kernels' unit squared) about its
    // centroid.
    vec3 mesh = at * u_cell;
    spread = u_variance_weight * max(source.m.w / source.p.w - dot(mesh, mesh), 0.0);
#endif
#if SA_KIND == 2
    // The top level reaches every receiver: the offset table, in chunks along z.
    int first = int(gl_WorkGroupID.z) * u_chunk;
    int last = min(first + u_chunk, u_offsets);
    for (int i = first; i < last; ++i) {
        ivec3 r = u_ratio * j + offsets[i].xyz;
        if (all(greaterThanEqual(r, ivec3(0))) && all(lessThan(r, u_rec_res)))
            addPair(j, r, at, source, face, spread);
    }
#else
    // Only receivers within FAR source cells of the centroid have a weight: the ball of
    // radius u_span receiver cells around it (a little more than ratio * FAR, so float
    // rounding loses none), one z slice per invocation, rows of x spans. The ratio-1 level
    // leaves the source's own cell out, as its taps do (aogpu.solid_angle.taps).
    vec3 centre = float(u_ratio) * (vec3(j) + at) - 0.5;   // in receiver indices
    if (u_reach_bit != 0u && gl_WorkGroupID.z == 0u) {
        ivec3 b0 = max(ivec3(floor((centre - u_span) / float(SA_REACH_BLOCK))), ivec3(0));
        ivec3 b1 = min(ivec3(floor((centre + u_span) / float(SA_REACH_BLOCK))), u_reach_res - 1);
        for (int bz = b0.z; bz <= b1.z; ++bz)
            for (int by = b0.y; by <= b1.y; ++by)
                for (int bx = b0.x; bx <= b1.x; ++bx)
                    atomicOr(reach[(bz * u_reach_res.y + by) * u_reach_res.x + bx], u_reach_bit);
    }
    int z = int(ceil(centre.z - u_span)) + int(gl_WorkGroupID.z);
    float dz = float(z) - centre.z;
    float slab = u_span * u_span - dz * dz;
    if (z < 0 || z >= u_rec_res.z || slab < 0.0)
        return;
    float hy = sqrt(slab);
    int y0 = max(int(ceil(centre.y - hy)), 0), y1 = min(int(floor(centre.y + hy)), u_rec_res.y - 1);
    for (int y = y0; y <= y1; ++y) {
        float dy = float(y) - centre.y;
        float hx = sqrt(max(slab - dy * dy, 0.0));
        int x0 = max(int(ceil(centre.x - hx)), 0), x1 = min(int(floor(centre.x + hx)), u_rec_res.x - 1);
        for (int x = x0; x <= x1; ++x) {
            ivec3 r = ivec3(x, y, z);
            if (u_ratio == 1 && r == j)
                continue;
            addPair(j, r, at, source, face, spread);
        }
    }
#endif
}
