"""Stage 3 (GPU): the 8 diagonal occlusion sweeps.

For each octant ``o`` a cell takes the swept values ``a, b, c`` of its three upstream
neighbours (one step against ``s_o`` on each axis; 0 outside the grid) and becomes
``v = w + (1 - w) * C(a, b, c)``. ``C`` is chosen by name from ``COMBINE_MODES``.
``aogpu.reference.sweep`` is the numpy mirror.

Two layouts, with identical results (see ``shaders/bake/sweep_*.comp``):

* ``"rows"``: one work group per octant, each invocation walks rows along x, a barrier per
  anti-diagonal of (y, z). Few barriers and long sequential runs: what CPU devices want.
* ``"planes"``: one dispatch per anti-diagonal plane x + y + z = k for all octants at once.
  Many invocations: what GPUs want.

Both compute only the cells downstream of a start box: the occupied box (the rest stays
0) or, for an incremental re-bake, the box of changed seeds (the rest keeps its values).
"""

from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

from .errors import GridError
from .gl.context import Context, device_choice
from .gl.octants import octant_layout, octant_texture, read_octants, scratch_octant_texture
from .grid import COMBINE_MODES, DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF, SWEEP_METHODS, Grid, N_OCTANTS, combine_lambda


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


def choose_method(ctx: Context, method: Optional[str] = None) -> str:
    """``method``, else ``$AOGPU_SWEEP``, else ``"rows"`` on CPU devices, ``"planes"`` on GPUs."""
    return device_choice(ctx, method, "AOGPU_SWEEP", "rows", "planes", SWEEP_METHODS, "sweep method")


def full_box(grid: Grid) -> np.ndarray:
    """The occupied box that skips nothing: (2, 3) int ``[lo, hi]`` inclusive, (x, y, z)."""
    return np.array([[0, 0, 0], np.array(grid.resolution) - 1])


def sweep(ctx: Context, grid: Grid, seeds: moderngl.Buffer, combine: str = DEFAULT_COMBINE,
          occupied: Optional[np.ndarray] = None, method: Optional[str] = None,
          out: Optional[moderngl.Texture3D] = None, exclude_self: bool = DEFAULT_EXCLUDE_SELF,
          reuse: bool = False) -> moderngl.Texture3D:
    """Run all 8 sweeps over ``seeds`` (the voxeliser's buffer); returns the swept
    values' octant texture (float32, :mod:`aogpu.gl.octants`; :func:`read_swept` reads it).

    ``exclude_self`` stores what each cell's upstream neighbours show it, without its own
    seed (Willmott's self-occlusion-free variant).

    ``occupied`` is an inclusive (2, 3) cell box, (x, y, z) order (``lo > hi``: empty). Cells
    whose upstream cone misses it are not computed and keep the output texture's value. Into
    a new texture (``out=None``, cleared), the box must hold every non-zero seed; into the
    previous bake's ``out``, every changed seed (an incremental re-bake).

    ``reuse`` (with ``out=None``): into the context's swept texture (:meth:`Context.scratch`,
    cleared the same way), which the next reusing sweep overwrites; the caller must not
    release it. llvmpipe zero-fills every new texture, at the cost of a whole sweep at 64^3.
    """
    ctx.make_current()
    method = choose_method(ctx, method)
    box = full_box(grid) if occupied is None else np.asarray(occupied, dtype=np.int64)
    swept = out
    if swept is None:
        # Skipped cells must read as 0; with nothing skipped the sweep writes every texel.
        skips = not np.array_equal(box, full_box(grid))
        swept = (scratch_octant_texture(ctx, "sweep out", grid.resolution, "f4", clear=skips) if reuse
                 else octant_texture(ctx, grid.resolution, "f4", clear=skips))
    # The voxeliser's atomic max wants a storage buffer (image atomics were 1.5-3x slower on
    # llvmpipe); the sweep reads up to 3 seeds a cell and wants an image. The buffer is in the
    # texture's texel order, so the copy is one upload on the device.
    seed_texture = scratch_octant_texture(ctx, "sweep seeds", grid.resolution, "u4", clear=False)
    seed_texture.write(seeds)
    seed_texture.bind_to_image(0, read=True, write=False)
    swept.bind_to_image(1, read=True, write=True)
    defines = {"AO_COMBINE": combine_define(combine), "AO_EXCLUDE_SELF": int(bool(exclude_self))}
    if method == "rows":
        defines["SWEEP_LOCAL_SIZE"] = _local_size(grid)
        shader = ctx.compute("bake/sweep_rows.comp", defines)
    else:
        shader = ctx.compute("bake/sweep_planes.comp", defines)
    shader["u_res"].value = grid.resolution
    shader["u_octant_step"].value = octant_layout(grid.resolution).step
    if combine == "scaled":
        shader["u_combine_lambda"].value = combine_lambda(grid.resolution)
    shader["u_occupied_lo"].value = tuple(int(v) for v in box[0])
    shader["u_occupied_hi"].value = tuple(int(v) for v in box[1])
    if method == "rows":
        for d0, d1 in diagonal_chunks(grid, defines["SWEEP_LOCAL_SIZE"]):
            shader["u_diagonals"].value = (d0, d1)
            shader.run(N_OCTANTS, 1, 1)
            ctx.gl.memory_barrier()  # the next chunk reads what this one wrote
    else:
        nx, ny, nz = grid.resolution
        for k in range(nx + ny + nz - 2):
            shader["u_plane"].value = k
            shader.run((nx + 7) // 8, (ny + 7) // 8, N_OCTANTS)
            ctx.gl.memory_barrier(ctx.gl.SHADER_IMAGE_ACCESS_BARRIER_BIT)
    ctx.gl.memory_barrier()
    return swept


def read_swept(grid: Grid, swept: moderngl.Texture3D) -> np.ndarray:
    """Swept values as (8, nz, ny, nx) float32."""
    return read_octants(swept, grid.resolution)
