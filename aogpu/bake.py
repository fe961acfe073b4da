"""``aogpu.bake``: run the stages in order -- mesh, bounds, upload, voxelise, sweep, encode, readback."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Any, Iterator, Optional, Sequence, Union

import numpy as np

from .encode import encode_to_buffer, read_volume
from .gl.context import Context, default_context
from .gl.octants import check_octant_layout
from .grid import N_OCTANTS, Grid, Resolution
from .cache import BakeCache
from .distance import (MAX_DISTANCE_RESOLUTION, check_distance_scale, distance, is_closed, read_distance,
                       upload_distance)
from .errors import GPUError, GridError
from .memory import estimate_memory, format_bytes, resolve_budget, with_distance, with_solid_angle
from .mesh import Mesh, MeshSource, load_mesh
from . import propagate as propagate_stage
from . import sweep as sweep_stage
from . import voxelize as voxelize_stage
from .options import BakeOptions
from .solid_angle import OWN_CELL_COMPOSITIONS
from .sweep import read_swept, sweep
from .voxelize import occupied_box, upload, voxelize
from .volume import AOVolume

#: The timed stages, in order. ``prepare`` is host work: loading and validating the mesh (none
#: for a prepared :class:`~aogpu.mesh.Mesh` or an unchanged Trimesh) and making the grid.
#: ``timings["total"]`` is the wall time of the whole ``bake()`` call, more than their sum.
STAGES = ("prepare", "upload", "voxelize", "sweep", "encode", "readback")
#: Timed with ``distance=True``: the distance passes (aogpu.distance), between sweep and encode.
DISTANCE_STAGE = "distance"


def check_device(options: BakeOptions, grid: Grid, ctx: Context, *, n_vertices: int = 0,
                 n_faces: int = 0) -> None:
    """Refuse, before allocating anything, a bake the device or the memory budget can't hold."""
    keep_octants, memory_budget = options.keep_octants, options.memory_budget
    limit = ctx.max_3d_texture_size
    if max(grid.resolution) > limit:
        raise GridError(
            f"resolution {grid.resolution} exceeds this device's largest 3D texture ({limit}); "
            "use a smaller resolution"
        )
    if options.propagation != "solid-angle":  # the sweep's seeds and swept values
        check_octant_layout(grid.resolution, limit)
    if options.distance:
        limit3 = MAX_DISTANCE_RESOLUTION
        if any(n > m for n, m in zip(grid.resolution, limit3)):
            raise GridError(
                f"a distance field at {grid.resolution[0]}x{grid.resolution[1]}x{grid.resolution[2]} is above "
                f"the largest the distance stage holds ({limit3[0]}x{limit3[1]}x{limit3[2]}); lower the resolution"
            )
        check_distance_scale(grid)
    need = estimate_memory(grid.resolution, n_vertices, n_faces, keep_octants)
    if options.distance:
        need = with_distance(need, grid.resolution, n_faces)
    if options.propagation == "solid-angle":
        need = with_solid_angle(need, grid.resolution, voxelised=options.distance)
    budget = resolve_budget(memory_budget)
    if need.total > budget:
        raise GridError(
            f"a bake at {grid.resolution[0]}x{grid.resolution[1]}x{grid.resolution[2]} needs about "
            f"{format_bytes(need.total)} ({format_bytes(need.device)} GPU + {format_bytes(need.host)} host), "
            f"above the memory budget of {format_bytes(budget)}; lower the resolution or raise the "
            "budget (memory_budget= or AOGPU_MEMORY_BUDGET)"
        )
    # The shaders index storage buffers of up to 8 values (the voxeliser's seeds) or 24 (the
    # solid-angle sums) per cell. GL promises access only up to GL_MAX_SHADER_STORAGE_BLOCK_SIZE (128 MiB
    # on llvmpipe, which in fact computes 192 MiB correctly; other drivers need not), and past
    # 2^31 values an int index wraps.
    ssbo = ctx.max_storage_block_size
    per_cell = need.largest_buffer // grid.n_cells
    if need.largest_buffer > ssbo or (per_cell // 4) * grid.n_cells >= 2**31:
        max_cells = min(ssbo // per_cell, (2**31 - 1) // (per_cell // 4))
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


def bake(mesh: MeshSource, options: Union[BakeOptions, Resolution, None] = None, *,
         cache: Optional[BakeCache] = None, context: Optional[Context] = None, **overrides: Any) -> AOVolume:
    """Bake a directional-occlusion volume on the GPU.

    ``mesh``: a path, ``trimesh.Trimesh``, ``(vertices, faces)`` or :class:`~aogpu.mesh.Mesh`.
    ``options``: a :class:`~aogpu.options.BakeOptions` (or, as before, just the resolution);
    keyword ``overrides`` name its fields (``resolution=64, two_sided=True, combine=...``, see
    :mod:`aogpu.options` for all of them and their defaults). With a
    :class:`~aogpu.cache.BakeCache`, an unchanged mesh and settings return the stored volume
    (its ``timings`` then hold ``cache_hit``). ``context`` reuses a :class:`Context` and its
    compiled programs. Returns an :class:`AOVolume` whose ``timings`` hold seconds per stage
    and the wall time of the call (``total``). A :class:`~aogpu.mesh.Mesh` (``aogpu.prepare``)
    or a Trimesh passed again keeps its GPU upload per grid on the context: baking it again
    does no O(faces) host work.
    """
    start = time.perf_counter()
    opts = BakeOptions.resolve(options, **overrides)
    m = load_mesh(mesh)
    grid = opts.grid(m)
    prepared = time.perf_counter() - start
    ctx = context or default_context()
    ctx.make_current()
    check_device(opts, grid, ctx, n_vertices=len(m.vertices), n_faces=len(m.faces))
    for _ in range(8):  # clear errors left by earlier, unrelated GL calls
        if ctx.gl.error == "GL_NO_ERROR":
            break
    key = opts.key(m, grid) if cache is not None else None
    if cache is not None:
        lookup = time.perf_counter()
        hit = cache.get(key)
        if hit is not None:
            hit.timings = {"cache_hit": time.perf_counter() - lookup, "total": time.perf_counter() - start}
            return hit
    timings: dict[str, float] = {"prepare": prepared}
    closed = is_closed(m) if opts.distance else False
    field = None
    if opts.propagation == "solid-angle":
        methods = ("columns", "solid-angle")
        distance_method = sweep_stage.choose_method(ctx, opts.sweep_method) if opts.distance else None
        data, field = _run_solid_angle(ctx, grid, m, opts, timings, distance_method, closed)
        octants = None
    else:
        methods = (voxelize_stage.choose_method(ctx, opts.voxelize_method),
                   sweep_stage.choose_method(ctx, opts.sweep_method))
        # Only a mesh the caller holds (prepared, or a Trimesh mapped to its Mesh) keeps its
        # upload; a mesh read from a path lives for this call only.
        keep_upload = m is mesh or type(mesh).__name__ == "Trimesh"
        data, octants, field = _run_stages(ctx, grid, m, methods, opts, timings, keep_upload, closed)
    settings = opts.metadata(m, method="gpu-sweep")
    settings["gl_renderer"] = ctx.renderer
    settings["voxelize_method"], settings["sweep_method"] = methods
    if field is not None:
        if not np.all(np.isfinite(field)):  # no cell meets the mesh: nothing to measure from
            raise GridError("no cell of the grid meets the mesh, so it has no distance field; give bounds "
                            "that hold the mesh (or bake without distance=True)")
        settings["distance"] = distance_settings(grid, closed)
    volume = AOVolume(data=data, bounds=grid.bounds.copy(), settings=settings, octants=octants,
                      timings=timings, distance=field)
    if cache is not None:
        cache.put(key, volume)
    timings["total"] = time.perf_counter() - start
    return volume


def distance_settings(grid: Grid, closed: bool) -> dict[str, Any]:
    """What a volume's metadata says about its distance field (units and sign)."""
    return {
        "units": "mesh",
        "signed": bool(closed),
        "sign": "negative inside (winding number along grid rows)" if closed else
                "unsigned: the mesh is not closed, so it has no inside",
        "sample": "cell centres",
        "cell": float(np.min(grid.cell_size)),
        "method": "danielsson-propagation+triangle-refine",
    }


def _run_stages(ctx: Context, grid: Grid, m: Mesh, methods: tuple[str, str], opts: BakeOptions,
                timings: dict, keep_upload: bool = False, closed: bool = False
                ) -> tuple[np.ndarray, Optional[np.ndarray], Optional[np.ndarray]]:
    resources = []
    try:
        with _stage(ctx, timings, "upload"):
            if keep_upload:
                key = ("upload", grid.bounds.tobytes(), grid.resolution, methods[0])
                mesh_gpu = ctx.keep(m, key, lambda: upload(ctx, grid, m, methods[0]))
            else:
                mesh_gpu = upload(ctx, grid, m, methods[0])
                resources.append(mesh_gpu)
            box = occupied_box(grid, m) if opts.skip_empty else None
        with _stage(ctx, timings, "voxelize"):
            coverage = voxelize(ctx, grid, mesh_gpu, opts.two_sided)
            resources.append(coverage)
        with _stage(ctx, timings, "sweep"):
            # Into the context's swept texture, reused from bake to bake (not released here).
            swept = sweep(ctx, grid, coverage.seeds, opts.combine, occupied=box, method=methods[1],
                          exclude_self=opts.exclude_self, reuse=True)
        result = None
        if opts.distance:
            with _stage(ctx, timings, DISTANCE_STAGE):
                # The seed pass walks the voxeliser's (triangle, column) pairs.
                columns = mesh_gpu if mesh_gpu.method == "columns" else upload(ctx, grid, m, "columns")
                if columns is not mesh_gpu:
                    resources.append(columns)
                result = _run_distance(ctx, grid, m, columns, coverage, closed, methods[1], resources, box)
        with _stage(ctx, timings, "encode"):
            texture = encode_to_buffer(ctx, grid, swept)  # read back only: no 3D texture needed
            resources.append(texture)
        with _stage(ctx, timings, "readback"):
            data = read_volume(grid, texture)
            octants = read_swept(grid, swept) if opts.keep_octants else None
            field = read_distance(grid, result)["distance"] if result is not None else None
    finally:
        for r in resources:
            r.release()
    return data, octants, field


def _run_distance(ctx: Context, grid: Grid, m: Mesh, columns, coverage, closed: bool, method: str,
                  resources: list, box: Optional[np.ndarray] = None):
    """The distance passes on the voxeliser's ``"columns"`` upload and its coverage, both
    propagations' ``distance`` stage; what it makes joins ``resources`` (the caller frees).
    ``box``, the occupied box (``skip_empty``), lets the propagation skip empty cones."""
    extra = upload_distance(ctx, grid, m, closed)
    resources.append(extra)
    result = distance(ctx, grid, columns, coverage.covered, extra, method, box)
    resources.append(result)
    return result


def _run_solid_angle(ctx: Context, grid: Grid, m: Mesh, opts: BakeOptions, timings: dict,
                     distance_method: Optional[str] = None, closed: bool = False
                     ) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """The solid-angle stages under the sweep's stage names: ``voxelize`` the clipped-area sums,
    ``sweep`` the pyramid and its level sums, whose last pass writes the texture (``encode`` 0).
    With a ``distance_method`` (the distance propagation's layout, ``rows`` or ``planes``) the
    ``distance`` stage also voxelises the mesh for the occupancy the distance field grows from
    (the sweep's bake gets it from its own voxelisation) and returns the field, else None."""
    working = propagate_stage.Working(ctx, grid)  # the context's, kept for the next bake
    resources = [working]
    try:
        with _stage(ctx, timings, "upload"):
            mesh_gpu = voxelize_stage.upload(ctx, grid, m, "columns")
            resources.append(mesh_gpu)
        with _stage(ctx, timings, "voxelize"):
            own = (propagate_stage.own_cell_target(grid, working)
                   if opts.composition in OWN_CELL_COMPOSITIONS else None)
            sums = propagate_stage.area_sums(ctx, grid, mesh_gpu, opts.two_sided, working, own)
        with _stage(ctx, timings, "sweep"):
            texture = propagate_stage.propagate_sums(ctx, grid, sums, working, opts.composition, own)
            resources.append(texture)
        result = None
        if distance_method is not None:
            with _stage(ctx, timings, DISTANCE_STAGE):
                coverage = voxelize(ctx, grid, mesh_gpu, opts.two_sided)
                resources.append(coverage)
                box = occupied_box(grid, m) if opts.skip_empty else None
                result = _run_distance(ctx, grid, m, mesh_gpu, coverage, closed, distance_method, resources, box)
        timings["encode"] = 0.0
        with _stage(ctx, timings, "readback"):
            data = read_volume(grid, texture)
            field = read_distance(grid, result)["distance"] if result is not None else None
    finally:
        for r in resources:
            r.release()
    return data, field
