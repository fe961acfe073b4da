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
from .grid import COMBINE_MODES, DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF, Grid, N_OCTANTS, combine_lambda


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


def sweep(ctx: Context, grid: Grid, seeds: moderngl.Buffer, combine: str = DEFAULT_COMBINE,
          exclude_self: bool = DEFAULT_EXCLUDE_SELF) -> moderngl.Buffer:
    """Run all 8 sweeps over ``seeds``; returns a new buffer of (8, nz, ny, nx) float32.

    ``exclude_self`` stores what each cell's upstream neighbours show it, without its own
    seed (Willmott's self-occlusion-free variant).
    """
    shader = ctx.compute("bake/sweep_rows.comp",
                         {"AO_COMBINE": combine_define(combine), "SWEEP_LOCAL_SIZE": _local_size(grid),
                          "AO_EXCLUDE_SELF": int(bool(exclude_self))})
    if combine == "scaled":
        shader["u_combine_lambda"].value = combine_lambda(grid.resolution)
    swept = ctx.gl.buffer(reserve=4 * N_OCTANTS * grid.n_cells)
    seeds.bind_to_storage_buffer(0)
    swept.bind_to_storage_buffer(1)
    shader["u_res"].value = grid.resolution
    shader.run(N_OCTANTS, 1, 1)
    ctx.gl.memory_barrier()
    return swept


def read_swept(grid: Grid, swept: moderngl.Buffer) -> np.ndarray:
    """Swept values as (8, nz, ny, nx) float32."""
    return np.frombuffer(swept.read(), dtype=np.float32).reshape((N_OCTANTS,) + grid.shape).copy()
