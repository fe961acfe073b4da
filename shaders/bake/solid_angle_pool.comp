#version 430
// Solid-angle propagation: level 0 from the fixed-point sums (u_from_fixed), or the next
// pyramid level from the one below (2x2x2 children; missing children count as 0). Areas are
// in units of the level's cell face (children / 4), moments about the coarse low corner in
// coarse cells. Mirrors aogpu.reference.propagate.pool. Cells are 3 vec4: (P+ xyz, A),
// (P- xyz, 0), (A * centroid xyz, 0). Every cell that holds surface (A > 0) is appended to
// the level's list of sources, for the scatter (solid_angle_scatter.comp); the list's order
// depends on scheduling, the sums the scatter makes of it do not (integer atomics).
layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;

layout(std430, binding = 0) readonly buffer Fine { vec4 fine[]; };
layout(std430, binding = 1) readonly buffer Sums { uint sums[]; };
layout(std430, binding = 2) writeonly buffer Coarse { vec4 coarse[]; };
layout(std430, binding = 3) buffer Sources { uint n_sources; uint sources[]; };

uniform ivec3 u_fine_res;    // (nx, ny, nz)
uniform ivec3 u_coarse_res;
uniform int u_from_fixed;
uniform float u_inv_fixed_scale;

void appendSource(int cell, float area)
{
    if (area > 0.0)
        sources[atomicAdd(n_sources, 1u)] = uint(cell);
}

void main()
{
    ivec3 c = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(c, u_coarse_res)))
        return;
    int out_ = ((c.z * u_coarse_res.y + c.y) * u_coarse_res.x + c.x) * 3;
    if (u_from_fixed != 0) {
        int base = out_ * 4;
        for (int v = 0; v < 3; ++v)
            coarse[out_ + v] = vec4(float(sums[base + 4 * v]), float(sums[base + 4 * v + 1]),
                                    float(sums[base + 4 * v + 2]), float(sums[base + 4 * v + 3])) * u_inv_fixed_scale;
        appendSource(out_ / 3, float(sums[base + 3]));
        return;
    }
    vec4 p = vec4(0.0), n = vec4(0.0), m = vec4(0.0);
    for (int i = 0; i < 8; ++i) {
        ivec3 shift = ivec3(i & 1, (i >> 1) & 1, i >> 2);
        ivec3 f = 2 * c + shift;
        if (any(greaterThanEqual(f, u_fine_res)))
            continue;
        int idx = ((f.z * u_fine_res.y + f.y) * u_fine_res.x + f.x) * 3;
        vec4 fp = fine[idx], fn = fine[idx + 1], fm = fine[idx + 2];
        p += fp * 0.25;
        n += fn * 0.25;
        m.xyz += (fm.xyz + fp.w * vec3(shift)) * 0.125;
    }
    coarse[out_] = p;
    coarse[out_ + 1] = n;
    coarse[out_ + 2] = m;
    appendSource(out_ / 3, p.w);
}
