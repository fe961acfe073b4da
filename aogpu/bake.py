"""``aogpu.bake``: run the stages in order -- mesh, bounds, upload, voxelise, sweep, encode, readback."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Iterator, Optional, Sequence

import numpy as np

from . import __version__
from .encode import encode, read_volume
from .gl.context import Context, default_context
from .grid import COMBINE_MODES, DEFAULT_COMBINE, DEFAULT_EPS, DEFAULT_EXCLUDE_SELF, Grid, Resolution, grown_bounds, parse_resolution
from .errors import GridError
from .mesh import Mesh, MeshSource, load_mesh
from .sweep import combine_define, read_swept, sweep
from .voxelize import upload, voxelize
from .volume import AOVolume

STAGES = ("upload", "voxelize", "sweep", "encode", "readback")


def make_grid(mesh: Mesh, resolution: Resolution = 32, eps: float = DEFAULT_EPS,
              bounds: Optional[Sequence[Sequence[float]]] = None) -> Grid:
    """The grid a bake uses: explicit ``bounds`` if given, else the mesh box grown by ``eps``."""
    res = parse_resolution(resolution)
    if bounds is None:
        mesh_box = mesh.bounds
        box = grown_bounds(mesh_box[0], mesh_box[1], eps)
    else:
        box = bounds
    return Grid.make(box, res)


def bake_settings(mesh: Mesh, grid: Grid, *, eps: float, explicit_bounds: bool, two_sided: bool,
                  combine: str, method: str) -> dict:
    return {
        "method": method,
        "combine": combine,
        "two_sided": bool(two_sided),
        "eps": None if explicit_bounds else float(eps),
        "bounds_mode": "explicit" if explicit_bounds else "grown",
        "mesh": mesh.name,
        "mesh_sha256": mesh.digest,
        "faces": int(len(mesh.faces)),
        "dropped_faces": int(mesh.dropped_faces),
        "aogpu_version": __version__,
    }


def check_settings(combine: str, grid: Grid, ctx: Optional[Context] = None) -> None:
    combine_define(combine)
    if ctx is not None:
        limit = ctx.max_3d_texture_size
        if max(grid.resolution) > limit:
            raise GridError(
                f"resolution {grid.resolution} exceeds this device's largest 3D texture ({limit}); "
                "use a smaller resolution"
            )


@contextmanager
def _stage(ctx: Context, timings: dict, name: str) -> Iterator[None]:
    start = time.perf_counter()
    yield
    ctx.gl.finish()  # llvmpipe's timer queries are meaningless; wall clock after finish()
    timings[name] = time.perf_counter() - start


def bake(mesh: MeshSource, resolution: Resolution = 32, *, eps: float = DEFAULT_EPS,
         bounds: Optional[Sequence[Sequence[float]]] = None, two_sided: bool = False,
         combine: str = DEFAULT_COMBINE, exclude_self: bool = DEFAULT_EXCLUDE_SELF, keep_octants: bool = False,
         context: Optional[Context] = None) -> AOVolume:
    """Bake a directional-occlusion volume on the GPU.

    ``mesh``: a path, ``trimesh.Trimesh`` or ``(vertices, faces)``. ``resolution``: int or
    ``(nx, ny, nz)``. ``eps`` grows the mesh box (ignored with explicit ``bounds``, (2, 3)
    mesh units). ``two_sided`` seeds back faces too. ``combine`` names the sweep's combine
    function (see ``aogpu.grid.COMBINE_MODES``); ``exclude_self`` leaves each cell's own seed
    out of what receivers there see (Willmott's self-occlusion-free variant). Returns an :class:`AOVolume` whose
    ``timings`` hold seconds per stage.
    """
    m = load_mesh(mesh)
    grid = make_grid(m, resolution, eps, bounds)
    ctx = context or default_context()
    check_settings(combine, grid, ctx)
    timings: dict[str, float] = {}
    resources = []
    try:
        with _stage(ctx, timings, "upload"):
            mesh_gpu = upload(ctx, grid, m)
            resources.append(mesh_gpu)
        with _stage(ctx, timings, "voxelize"):
            coverage = voxelize(ctx, grid, mesh_gpu, two_sided)
            resources.append(coverage)
        with _stage(ctx, timings, "sweep"):
            swept = sweep(ctx, grid, coverage.seeds, combine, exclude_self)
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
    timings["total"] = sum(timings[s] for s in STAGES)
    settings = bake_settings(m, grid, eps=eps, explicit_bounds=bounds is not None, two_sided=two_sided,
                             combine=combine, method="gpu-sweep")
    settings["exclude_self"] = bool(exclude_self)
    settings["gl_renderer"] = ctx.renderer
    return AOVolume(data=data, bounds=grid.bounds.copy(), settings=settings, octants=octants,
                    timings=timings)
