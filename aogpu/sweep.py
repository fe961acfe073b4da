"""Stage 3 (GPU): the 8 diagonal occlusion sweeps.

For each octant ``o`` a cell takes the swept values ``a, b, c`` of its three upstream
neighbours (one step against ``s_o`` on each axis; 0 outside the grid) and becomes
``v = w + (1 - w) * C(a, b, c)``. ``C`` is chosen by name from ``COMBINE_MODES``.
``aogpu.reference.sweep`` is the numpy mirror.
"""

from __future__ import annotations

import moderngl
import numpy as np

from .errors import GridError
from .gl.context import Context
from .grid import COMBINE_MODES, Grid, N_OCTANTS


def combine_define(combine: str) -> int:
    """The ``AO_COMBINE`` value of a combine mode; raises :class:`GridError` for unknown names."""
    try:
        return COMBINE_MODES.index(combine)
    except ValueError:
        raise GridError(f"unknown combine function {combine!r}; choose one of {', '.join(COMBINE_MODES)}") from None


def _local_size(grid: Grid) -> int:
    # Rows on one anti-diagonal are at most min(ny, nz); a power of two up to 256 keeps the
    # number of compiled variants small.
    rows = min(grid.resolution[1], grid.resolution[2])
    size = 1
    while size < rows and size < 256:
        size *= 2
    return size


#: Loop iterations one invocation may run per dispatch. llvmpipe (gallivm) stops every loop
#: of a shader after 65535 iterations in total, silently; this leaves a margin.
MAX_LOOP_ITERATIONS = 60000


def diagonal_chunks(grid: Grid, local_size: int) -> list[tuple[int, int]]:
    """Ranges ``[d0, d1)`` of anti-diagonals ``y + z = d``, one per dispatch.

    An invocation walks ``ceil(rows / local_size)`` rows of ``nx`` cells per diagonal, plus
    the loop tests; chunks keep that below :data:`MAX_LOOP_ITERATIONS`.
    """
    nx, ny, nz = grid.resolution
    n_diagonals = ny + nz - 1
    rows = min(ny, nz)
    per_diagonal = -(-rows // local_size) * (nx + 1) + 2
    step = max(1, MAX_LOOP_ITERATIONS // per_diagonal)
    return [(d, min(d + step, n_diagonals)) for d in range(0, n_diagonals, step)]


def sweep(ctx: Context, grid: Grid, seeds: moderngl.Buffer, combine: str = "willmott") -> moderngl.Buffer:
    """Run all 8 sweeps over ``seeds``; returns a new buffer of (8, nz, ny, nx) float32."""
    local_size = _local_size(grid)
    shader = ctx.compute("bake/sweep_rows.comp",
                         {"AO_COMBINE": combine_define(combine), "SWEEP_LOCAL_SIZE": local_size})
    swept = ctx.gl.buffer(reserve=4 * N_OCTANTS * grid.n_cells)
    seeds.bind_to_storage_buffer(0)
    swept.bind_to_storage_buffer(1)
    shader["u_res"].value = grid.resolution
    for d0, d1 in diagonal_chunks(grid, local_size):
        shader["u_diagonals"].value = (d0, d1)
        shader.run(N_OCTANTS, 1, 1)
        ctx.gl.memory_barrier()  # the next chunk reads what this one wrote
    return swept


def read_swept(grid: Grid, swept: moderngl.Buffer) -> np.ndarray:
    """Swept values as (8, nz, ny, nx) float32."""
    return np.frombuffer(swept.read(), dtype=np.float32).reshape((N_OCTANTS,) + grid.shape).copy()
