"""``LiveBake``: a bake that stays on the GPU and re-bakes local edits incrementally.

A seed changes only in cells that an edited triangle touches, before or after the edit; a
swept value changes only downstream of those cells. So an update zeroes the seeds in the box
of touched cells, voxelises again just the triangles that can reach that box, re-sweeps only
the cells downstream of it in each octant (the rest keep their values) and encodes. The
result equals a full bake of the edited mesh on the same grid, bit for bit (tested).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Any, Iterator, Optional, Union

import numpy as np

from .bake import check_device
from .encode import encode, read_volume
from .errors import MeshError
from .gl.context import Context, default_context
from .grid import Grid, Resolution
from .mesh import Mesh, MeshSource, load_mesh
from .options import BakeOptions
from .sweep import choose_method as choose_sweep
from .sweep import read_swept, sweep
from .voxelize import (EMPTY_BOX, Coverage, cell_box, choose_method, clear_box, occupied_box, touch_range,
                       upload, voxelize)
from .volume import AOVolume


def touched_box(grid: Grid, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Inclusive cell box (2, 3) of every cell the triangles can touch (closed rule, float32
    grid coordinates as the voxeliser sees them); ``lo > hi`` when there are none."""
    if len(faces) == 0:
        return EMPTY_BOX.copy()
    g = grid.to_grid(vertices[np.unique(faces)]).astype(np.float32)
    return cell_box(grid, g.min(axis=0), g.max(axis=0))


def _union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if np.any(a[0] > a[1]):
        return b
    if np.any(b[0] > b[1]):
        return a
    return np.stack([np.minimum(a[0], b[0]), np.maximum(a[1], b[1])])


class LiveBake:
    """Keeps a mesh's seeds, swept octants and volume texture on the GPU between edits.

    The grid is fixed at construction (explicit ``bounds`` or the first mesh's grown box);
    geometry moved outside it is clipped, as in any bake on explicit bounds.
    """

    def __init__(self, mesh: MeshSource, options: Union[BakeOptions, Resolution, None] = None, *,
                 context: Optional[Context] = None, **overrides: Any) -> None:
        self.options = BakeOptions.resolve(options, **overrides)
        self.mesh = load_mesh(mesh)
        self.grid = self.options.grid(self.mesh)
        self.ctx = context or default_context()
        check_device(self.options, self.grid, self.ctx, n_vertices=len(self.mesh.vertices),
                     n_faces=len(self.mesh.faces))
        self._faces = self.mesh.faces.copy()  # the topology every update must keep
        self.ctx.make_current()
        self.timings: dict[str, float] = {}
        self.coverage: Optional[Coverage] = None
        self.swept = None
        self.texture = None
        with self._timed("full"):
            self._full()

    @contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        yield
        self.ctx.gl.finish()
        self.timings[stage] = time.perf_counter() - start

    def _voxelize(self, mesh: Mesh, into: Optional[Coverage]) -> Coverage:
        up = upload(self.ctx, self.grid, mesh, choose_method(self.ctx, self.options.voxelize_method))
        try:
            return voxelize(self.ctx, self.grid, up, self.options.two_sided, into=into)
        finally:
            up.release()

    def _encode(self) -> None:
        if self.texture is not None:
            self.texture.release()
        self.texture = encode(self.ctx, self.grid, self.swept)

    def _full(self) -> None:
        self.coverage = self._voxelize(self.mesh, None)
        o = self.options
        self.swept = sweep(self.ctx, self.grid, self.coverage.seeds, o.combine,
                           occupied=occupied_box(self.grid, self.mesh) if o.skip_empty else None,
                           method=choose_sweep(self.ctx, o.sweep_method), exclude_self=o.exclude_self)
        self._encode()

    def update(self, vertices: np.ndarray) -> dict[str, float]:
        """Move the vertices (same faces); re-bake what the move can change. Returns seconds
        per stage (``clear``, ``voxelize``, ``sweep``, ``encode``) and the dirty box size."""
        v = np.asarray(vertices, dtype=np.float64)
        if v.shape != self.mesh.vertices.shape:
            raise MeshError(f"an update keeps the vertex count: expected {self.mesh.vertices.shape}, got {v.shape}")
        new_mesh = load_mesh((v, self._faces))
        moved = np.any(v != self.mesh.vertices, axis=1)
        changed = self._faces[moved[self._faces].any(axis=1)]
        dirty = _union(touched_box(self.grid, self.mesh.vertices, changed), touched_box(self.grid, v, changed))
        self.timings = {"dirty_cells": float(np.prod(np.maximum(dirty[1] - dirty[0] + 1, 0)))}
        self.ctx.make_current()
        if self.timings["dirty_cells"] == 0:
            self.mesh = new_mesh
            return self.timings
        with self._timed("clear"):
            clear_box(self.ctx, self.grid, self.coverage, dirty)
        with self._timed("voxelize"):
            # Every triangle that can touch the dirty box lands again; those that also reach
            # outside it rewrite values that are already there (atomic max).
            g = self.grid.to_grid(v).astype(np.float32)[new_mesh.faces]
            lo, hi = touch_range(np.minimum(np.minimum(g[:, 0], g[:, 1]), g[:, 2]),
                                 np.maximum(np.maximum(g[:, 0], g[:, 1]), g[:, 2]))
            near = np.all((hi >= dirty[0]) & (lo <= dirty[1]), axis=1)
            if near.any():
                subset = Mesh(vertices=v, faces=new_mesh.faces[near], name=new_mesh.name,
                              normals=new_mesh.normals[near], box=new_mesh.bounds)
                self._voxelize(subset, self.coverage)
        with self._timed("sweep"):
            o = self.options
            sweep(self.ctx, self.grid, self.coverage.seeds, o.combine, occupied=dirty,
                  method=choose_sweep(self.ctx, o.sweep_method), out=self.swept, exclude_self=o.exclude_self)
        with self._timed("encode"):
            self._encode()
        self.mesh = new_mesh
        return self.timings

    def volume(self, keep_octants: Optional[bool] = None) -> AOVolume:
        """Read the current volume back (the texture itself stays on the GPU: ``.texture``);
        ``keep_octants`` (default: the options') also reads the swept octants."""
        self.ctx.make_current()
        data = read_volume(self.grid, self.texture)
        keep = self.options.keep_octants if keep_octants is None else keep_octants
        octants = read_swept(self.grid, self.swept) if keep else None
        settings = self.options.metadata(self.mesh, method="gpu-sweep-live")
        return AOVolume(data=data, bounds=self.grid.bounds.copy(), settings=settings, octants=octants,
                        timings=dict(self.timings))

    def release(self) -> None:
        for r in (self.coverage, self.swept, self.texture):
            if r is not None:
                r.release()
        self.coverage = self.swept = self.texture = None
