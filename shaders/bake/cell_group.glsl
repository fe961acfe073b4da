// The work-group shape of the passes that run one invocation per cell of a 3D grid (the
// solid-angle pool and composition, the distance field's resolve and refine): 8 along x keeps
// one SIMD row of llvmpipe on consecutive cells (4 x 4 x 4 was 1.1-1.4x slower there), and 64
// invocations suit GPUs' warps and waves. aogpu.gl.dispatch.CELL_GROUP is the same shape.
layout(local_size_x = 8, local_size_y = 4, local_size_z = 2) in;
