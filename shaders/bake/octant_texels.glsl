// Per-octant cell values (seeds, swept values) keep one texel order on the GPU, in a 3D
// texture or a buffer alike: the 8 octants side by side along the grid's shortest axis
// (aogpu/gl/octants.py). Octant o's cell is texel cell + o * u_octant_step.
uniform ivec3 u_octant_step;

ivec3 octantTexel(int o, ivec3 cell)
{
    return cell + o * u_octant_step;
}

// Buffer indices of the same texels, for a grid of res cells (x fastest, the texture's size):
// octant o's cell is at octantIndex(cell, res) + o * octantStride(res).
int octantIndex(ivec3 cell, ivec3 res)
{
    ivec3 size = res + 7 * u_octant_step;
    return (cell.z * size.y + cell.y) * size.x + cell.x;
}

int octantStride(ivec3 res)
{
    return octantIndex(u_octant_step, res);
}
