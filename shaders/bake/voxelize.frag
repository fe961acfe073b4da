#version 430
// Conservative voxelisation (raster path), step 2: this fragment is one grid column of the
// triangle's projection; test its cells exactly and record coverage and seeds.
#define AO_VOXELIZE_WRITES
#include "bake/voxelize_common.glsl"

flat in vec3 g_a;
flat in vec3 g_b;
flat in vec3 g_c;
flat in int g_axis;
flat in vec4 g_seed_lo;
flat in vec4 g_seed_hi;

void main()
{
    ivec2 pix = ivec2(gl_FragCoord.xy);
    ivec2 planeRes = ivec2(projectToPlane(vec3(u_res), g_axis));
    if (pix.x >= planeRes.x || pix.y >= planeRes.y)
        return;
    float faceSeeds[8] = float[8](g_seed_lo.x, g_seed_lo.y, g_seed_lo.z, g_seed_lo.w,
                                  g_seed_hi.x, g_seed_hi.y, g_seed_hi.z, g_seed_hi.w);
    voxelizeColumn(pix, g_axis, g_a, g_b, g_c, faceSeeds);
}
