"""``aogpu.reference.bake``: the whole pipeline on the CPU, mirroring ``aogpu.bake``."""

from __future__ import annotations

import time
from typing import Optional, Sequence

import numpy as np

from ..bake import bake_settings, check_propagation, check_settings, make_grid
from ..grid import DEFAULT_COMBINE, DEFAULT_EPS, DEFAULT_EXCLUDE_SELF, Resolution
from ..mesh import MeshSource, load_mesh
from ..voxelize import face_normals, grid_vertices
from ..volume import AOVolume
from . import propagate as solid_angle
from .encode import encode
from .sweep import sweep
from .voxelize import voxelize


def bake(mesh: MeshSource, resolution: Resolution = 32, *, eps: float = DEFAULT_EPS,
         bounds: Optional[Sequence[Sequence[float]]] = None, two_sided: bool = False,
         combine: str = DEFAULT_COMBINE, exclude_self: bool = DEFAULT_EXCLUDE_SELF, keep_octants: bool = False,
         propagation: str = "sweep") -> AOVolume:
    """Same arguments and result type as :func:`aogpu.bake`, computed in float64 numpy.

    The voxeliser sees the same float32 grid-space vertices as the GPU.
    """
    check_propagation(propagation, keep_octants)
    m = load_mesh(mesh)
    grid = make_grid(m, resolution, eps, bounds)
    check_settings(combine, grid)
    timings = {}
    if propagation == "solid-angle":
        t0 = time.perf_counter()
        seeds = solid_angle.area_seeds(grid, grid_vertices(grid, m), m.faces, two_sided)
        t1 = time.perf_counter()
        data = solid_angle.encode(solid_angle.propagate(seeds, grid.cell_size))
        t2 = time.perf_counter()
        timings.update(voxelize=t1 - t0, sweep=t2 - t1, encode=0.0, total=t2 - t0)
        settings = bake_settings(m, grid, eps=eps, explicit_bounds=bounds is not None, two_sided=two_sided,
                                 combine=combine, exclude_self=exclude_self, method="reference",
                                 propagation=propagation)
        return AOVolume(data=data.astype(np.float32), bounds=grid.bounds.copy(), settings=settings,
                        octants=None, timings=timings)
    t0 = time.perf_counter()
    seeds, _covered = voxelize(grid, grid_vertices(grid, m), m.faces, face_normals(m), two_sided)
    t1 = time.perf_counter()
    swept = sweep(seeds, combine, exclude_self)
    t2 = time.perf_counter()
    data = encode(swept)
    t3 = time.perf_counter()
    timings.update(voxelize=t1 - t0, sweep=t2 - t1, encode=t3 - t2, total=t3 - t0)
    settings = bake_settings(m, grid, eps=eps, explicit_bounds=bounds is not None, two_sided=two_sided,
                             combine=combine, exclude_self=exclude_self, method="reference",
                             propagation=propagation)
    return AOVolume(data=data.astype(np.float32), bounds=grid.bounds.copy(), settings=settings,
                    octants=swept.astype(np.float32) if keep_octants else None, timings=timings)
