"""``aogpu.bake``: run the stages in order -- mesh, bounds, upload, voxelise, sweep, encode, readback."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Iterator, Optional, Sequence

import numpy as np

from .version import __version__
from .encode import encode, read_volume
from .gl.context import Context, default_context
from .grid import (DEFAULT_COMBINE, DEFAULT_EPS, DEFAULT_EXCLUDE_SELF, N_OCTANTS, CellSize, Grid, Longest,
                   Resolution, fitted_grid, grown_bounds, parse_resolution)
from .cache import BakeCache, bake_key
from .errors import GPUError, GridError
from .memory import estimate_memory, format_bytes, resolve_budget
from .mesh import Mesh, MeshSource, load_mesh
from . import sweep as sweep_stage
from . import voxelize as voxelize_stage
from .sweep import combine_define, read_swept, sweep
from .voxelize import occupied_box, upload, voxelize
from .volume import AOVolume

STAGES = ("upload", "voxelize", "sweep", "encode", "readback")


def make_grid(mesh: Mesh, resolution: Resolution = 32, eps: float = DEFAULT_EPS,
              bounds: Optional[Sequence[Sequence[float]]] = None) -> Grid:
    """The grid a bake uses: explicit ``bounds`` if given, else the mesh box grown by ``eps``.

    ``resolution`` is an int (a cube), ``(nx, ny, nz)``, or :class:`~aogpu.grid.Longest` /
    :class:`~aogpu.grid.CellSize` for cubic cells in a grid shaped like the box.
    """
    if bounds is None:
        mesh_box = mesh.bounds
        box = grown_bounds(mesh_box[0], mesh_box[1], eps)
    else:
        box = bounds
    if isinstance(resolution, (Longest, CellSize)):
        return fitted_grid(np.asarray(box, dtype=np.float64), resolution)
    return Grid.make(box, parse_resolution(resolution))


def bake_settings(mesh: Mesh, grid: Grid, *, eps: float, explicit_bounds: bool, two_sided: bool,
                  combine: str, exclude_self: bool, method: str) -> dict:
    return {
        "method": method,
        "combine": combine,
        "exclude_self": bool(exclude_self),
        "two_sided": bool(two_sided),
        "eps": None if explicit_bounds else float(eps),
        "bounds_mode": "explicit" if explicit_bounds else "grown",
        "mesh": mesh.name,
        "mesh_sha256": mesh.digest,
        "faces": int(len(mesh.faces)),
        "dropped_faces": int(mesh.dropped_faces),
        "aogpu_version": __version__,
    }


def check_settings(combine: str, grid: Grid, ctx: Optional[Context] = None, *, n_vertices: int = 0,
                   n_faces: int = 0, keep_octants: bool = False,
                   memory_budget: Optional[object] = None) -> None:
    """Refuse, before allocating anything, a bake the device or the memory budget can't hold."""
    combine_define(combine)
    if ctx is None:
        return
    limit = ctx.max_3d_texture_size
    if max(grid.resolution) > limit:
        raise GridError(
            f"resolution {grid.resolution} exceeds this device's largest 3D texture ({limit}); "
            "use a smaller resolution"
        )
    need = estimate_memory(grid.resolution, n_vertices, n_faces, keep_octants)
    budget = resolve_budget(memory_budget)
    if need.total > budget:
        raise GridError(
            f"a bake at {grid.resolution[0]}x{grid.resolution[1]}x{grid.resolution[2]} needs about "
            f"{format_bytes(need.total)} ({format_bytes(need.device)} GPU + {format_bytes(need.host)} host), "
            f"above the memory budget of {format_bytes(budget)}; lower the resolution or raise the "
            "budget (memory_budget= or AOGPU_MEMORY_BUDGET)"
        )
    # The shaders index one storage buffer of 8 values per cell. GL promises access only up
    # to GL_MAX_SHADER_STORAGE_BLOCK_SIZE (128 MiB on llvmpipe, which in fact computes 192 MiB
    # correctly; other drivers need not), and past 2^31 values an int index wraps.
    ssbo = ctx.max_storage_block_size
    if need.largest_buffer > ssbo or N_OCTANTS * grid.n_cells >= 2**31:
        max_cells = min(ssbo // (4 * N_OCTANTS), (2**31 - 1) // N_OCTANTS)
        raise GridError(
            f"a bake at {grid.resolution[0]}x{grid.resolution[1]}x{grid.resolution[2]} needs a "
            f"{format_bytes(need.largest_buffer)} storage buffer, above this device's limit of "
            f"{format_bytes(ssbo)} (GL_MAX_SHADER_STORAGE_BLOCK_SIZE); use at most {max_cells} cells "
            f"(about {int(round(max_cells ** (1 / 3)))}^3)"
        )


@contextmanager
def _stage(ctx: Context, timings: dict, name: str) -> Iterator[None]:
    """Wall clock after ``glFinish`` for every device; on hardware also a GL timer query
    (``gpu_<stage>``), the right tool there. llvmpipe's timer queries are meaningless."""
    query = None if ctx.is_software else ctx.timer_query()
    start = time.perf_counter()
    if query is not None:
        with query:
            yield
    else:
        yield
    ctx.gl.finish()
    timings[name] = time.perf_counter() - start
    if query is not None:
        timings[f"gpu_{name}"] = query.elapsed * 1e-9
    # A failed GL call does nothing and says so only here (a too-large dispatch once left a
    # whole volume zero): refuse to return such output.
    error = ctx.gl.error
    if error != "GL_NO_ERROR":
        raise GPUError(f"the GPU reported {error} in the {name} stage; the volume would be wrong "
                       "(please report this with `aogpu info`)")


def bake(mesh: MeshSource, resolution: Resolution = 32, *, eps: float = DEFAULT_EPS,
         bounds: Optional[Sequence[Sequence[float]]] = None, two_sided: bool = False,
         combine: str = DEFAULT_COMBINE, exclude_self: bool = DEFAULT_EXCLUDE_SELF, keep_octants: bool = False,
         voxelize_method: Optional[str] = None, sweep_method: Optional[str] = None,
         skip_empty: bool = True, cache: Optional["BakeCache"] = None,
         context: Optional[Context] = None, memory_budget: Optional[object] = None) -> AOVolume:
    """Bake a directional-occlusion volume on the GPU.

    ``mesh``: a path, ``trimesh.Trimesh`` or ``(vertices, faces)``. ``resolution``: int or
    ``(nx, ny, nz)``. ``eps`` grows the mesh box (ignored with explicit ``bounds``, (2, 3)
    mesh units). ``two_sided`` seeds back faces too. ``combine`` names the sweep's combine
    function (see ``aogpu.grid.COMBINE_MODES``); ``exclude_self`` leaves each cell's own seed
    out of what receivers there see (Willmott's self-occlusion-free variant). ``voxelize_method`` is ``"raster"`` or
    ``"columns"`` and ``sweep_method`` ``"rows"`` or ``"planes"`` (defaults: per device, see
    ``choose_method`` in :mod:`aogpu.voxelize` and :mod:`aogpu.sweep`). ``skip_empty`` lets
    the sweep skip cells upstream of the mesh's box (identical results). With a
    :class:`~aogpu.cache.BakeCache`, an unchanged mesh and settings return the stored volume
    (its ``timings`` then hold ``cache_hit``). ``memory_budget`` (bytes, or ``"4G"``;
    default ``$AOGPU_MEMORY_BUDGET`` else 4 GiB) caps :func:`estimate_memory`. Returns an
    :class:`AOVolume` whose ``timings`` hold seconds per stage.
    """
    m = load_mesh(mesh)
    grid = make_grid(m, resolution, eps, bounds)
    ctx = context or default_context()
    ctx.make_current()
    check_settings(combine, grid, ctx, n_vertices=len(m.vertices), n_faces=len(m.faces),
                   keep_octants=keep_octants, memory_budget=memory_budget)
    for _ in range(8):  # clear errors left by earlier, unrelated GL calls
        if ctx.gl.error == "GL_NO_ERROR":
            break
    key = bake_key(m, grid, two_sided, combine, exclude_self, keep_octants) if cache is not None else None
    if cache is not None:
        start = time.perf_counter()
        hit = cache.get(key)
        if hit is not None:
            hit.timings = {"cache_hit": time.perf_counter() - start}
            return hit
    methods = (voxelize_stage.choose_method(ctx, voxelize_method), sweep_stage.choose_method(ctx, sweep_method))
    timings: dict[str, float] = {}
    data, octants = _run_stages(ctx, grid, m, methods, two_sided, combine, exclude_self, keep_octants, skip_empty,
                                timings)
    timings["total"] = sum(timings[s] for s in STAGES)
    settings = bake_settings(m, grid, eps=eps, explicit_bounds=bounds is not None, two_sided=two_sided,
                             combine=combine, exclude_self=exclude_self, method="gpu-sweep")
    settings["gl_renderer"] = ctx.renderer
    settings["voxelize_method"], settings["sweep_method"] = methods
    volume = AOVolume(data=data, bounds=grid.bounds.copy(), settings=settings, octants=octants,
                      timings=timings)
    if cache is not None:
        cache.put(key, volume)
    return volume


def _run_stages(ctx: Context, grid: Grid, m: Mesh, methods: tuple[str, str], two_sided: bool, combine: str,
                exclude_self: bool,
                keep_octants: bool, skip_empty: bool, timings: dict) -> tuple[np.ndarray, Optional[np.ndarray]]:
    resources = []
    try:
        with _stage(ctx, timings, "upload"):
            mesh_gpu = upload(ctx, grid, m, methods[0])
            box = occupied_box(grid, m) if skip_empty else None
            resources.append(mesh_gpu)
        with _stage(ctx, timings, "voxelize"):
            coverage = voxelize(ctx, grid, mesh_gpu, two_sided)
            resources.append(coverage)
        with _stage(ctx, timings, "sweep"):
            swept = sweep(ctx, grid, coverage.seeds, combine, occupied=box, method=methods[1],
                          exclude_self=exclude_self)
            resources.append(swept)
        with _stage(ctx, timings, "encode"):
            texture = encode(ctx, grid, swept)
            resources.append(texture)
        with _stage(ctx, timings, "readback"):
            data = read_volume(grid, texture)
            octants = read_swept(grid, swept) if keep_octants else None
    finally:
        for r in resources:
            r.release()
    return data, octants
