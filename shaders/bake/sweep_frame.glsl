// Octant o's flipped frame, shared by the occlusion sweep and the distance propagation:
// x' = x when s_o.x > 0, else nx-1-x (likewise y and z), so every cell depends on its
// neighbours at x'-1, y'-1 and z'-1; and the first cell whose upstream cone can hold a cell
// of the box [u_occupied_lo, u_occupied_hi] (every cell a triangle can touch, or every one
// whose seed changed). Before it on any axis a cell's cone misses the box. Needs u_res.

uniform ivec3 u_occupied_lo;   // inclusive box of cells any triangle can touch (grid frame)
uniform ivec3 u_occupied_hi;

// First computed cell of octant o in its flipped frame.
ivec3 firstCell(ivec3 s)
{
    return ivec3(s.x > 0 ? u_occupied_lo.x : u_res.x - 1 - u_occupied_hi.x,
                 s.y > 0 ? u_occupied_lo.y : u_res.y - 1 - u_occupied_hi.y,
                 s.z > 0 ? u_occupied_lo.z : u_res.z - 1 - u_occupied_hi.z);
}

// Flipped-frame coordinate back to the grid.
int unflip(int f, int s, int n) { return s > 0 ? f : n - 1 - f; }
