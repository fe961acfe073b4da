"""An exclusive prefix sum of uint32 on the GPU (``shaders/bake/scan.comp``): blocks of
1024 elements are scanned in shared memory, their totals scanned the same way, recursively,
and added back. Its numpy mirror is ``np.cumsum`` shifted by one."""

from __future__ import annotations

import moderngl

from .context import Context
from .dispatch import dispatch_2d

#: Elements one work group scans (``SCAN_THREADS * SCAN_PER_THREAD`` in the shader).
SCAN_BLOCK = 1024


def exclusive_scan(ctx: Context, data: moderngl.Buffer, n: int) -> None:
    """Replace the first ``n`` uint32 of ``data`` by their exclusive prefix sum. The caller
    keeps the total below 2^32 (the sums wrap silently past it)."""
    if n <= 0:
        return
    gl = ctx.gl
    blocks = -(-n // SCAN_BLOCK)
    shader = ctx.compute("bake/scan.comp")
    sums = gl.buffer(reserve=4 * blocks)

    def run(mode: int) -> None:  # mode 0: scan the blocks; 1: add the scanned totals
        shader["u_n"].value = n
        shader["u_mode"].value = mode
        data.bind_to_storage_buffer(0)
        sums.bind_to_storage_buffer(1)
        shader.run(*dispatch_2d(blocks))
        gl.memory_barrier()

    try:
        run(0)
        if blocks > 1:
            exclusive_scan(ctx, sums, blocks)  # rebinds and resets the uniforms: run() sets them again
            run(1)
    finally:
        sums.release()
