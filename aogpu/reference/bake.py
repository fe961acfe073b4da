"""``aogpu.reference.bake``: the whole pipeline on the CPU, mirroring ``aogpu.bake``."""

from __future__ import annotations

import time
from typing import Any, Optional, Union

import numpy as np

from ..bake import distance_settings
from ..errors import GridError
from ..mesh import MeshSource, load_mesh
from ..options import BakeOptions
from ..solid_angle import OWN_CELL_COMPOSITIONS
from ..grid import Resolution
from ..voxelize import face_normals, grid_vertices
from ..volume import AOVolume
from . import propagate as solid_angle
from . import own_cell, propagate_tensor, propagate_visibility
from ..distance import is_closed
from .distance import distance_field
from .encode import encode
from .sweep import sweep
from .voxelize import voxelize


#: Summaries of a cell's surface the reference's solid-angle propagation can use: ``tensor``
#: (what the GPU bakes since stop 25, :mod:`.propagate_tensor`) and ``axes``, the per-axis
#: parts the GPU baked before (:func:`.propagate.area_seeds`), kept to compare.
SUMMARIES = ("tensor", "axes")
#: Compositions of the reference's solid-angle levels: the GPU's and stop 25's
#: (:data:`.propagate.COMPOSITIONS`), and the near-to-far visibility prototypes on the tensor
#: summary (:data:`.propagate_visibility.COMPOSITION_RECEIVERS`).
COMPOSITIONS = solid_angle.COMPOSITIONS + tuple(propagate_visibility.COMPOSITION_RECEIVERS)


def bake(mesh: MeshSource, options: Union[BakeOptions, Resolution, None] = None, *, summary: str = "tensor",
         composition: Optional[str] = None, **overrides: Any) -> AOVolume:
    """Same arguments and result type as :func:`aogpu.bake`, computed in float64 numpy.

    The voxeliser sees the same float32 grid-space vertices as the GPU. ``speed`` and
    ``limit`` options (layouts, skipping, memory budget) do not apply to it. ``summary`` (one
    of :data:`SUMMARIES`) and ``composition`` (one of :data:`COMPOSITIONS`) apply to
    ``propagation="solid-angle"`` only; the GPU bakes ``"tensor"`` and the compositions of
    :data:`aogpu.solid_angle.COMPOSITIONS`. ``composition`` None takes the options' (their
    ``composition`` field), which a prototype's name here overrides.
    """
    if summary not in SUMMARIES:
        raise GridError(f"summary must be one of {', '.join(SUMMARIES)}, not {summary!r}")
    opts = BakeOptions.resolve(options, **overrides)
    if composition is None:
        composition = opts.composition
    elif opts.composition != "bands" and composition != opts.composition:
        raise GridError(f"composition={composition!r} contradicts the options' {opts.composition!r}; give one")
    if composition not in COMPOSITIONS:
        raise GridError(f"composition must be one of {', '.join(COMPOSITIONS)}, not {composition!r}")
    if composition in propagate_visibility.COMPOSITION_RECEIVERS and summary != "tensor":
        raise GridError(f"composition={composition!r} is a prototype on the tensor summary; leave summary at 'tensor'")
    for name, value, default in (("summary", summary, "tensor"), ("composition", composition, "bands")):
        if value != default and opts.propagation != "solid-angle":
            raise GridError(f"{name}={value!r} is a solid-angle propagation's; pass propagation='solid-angle'")
    m = load_mesh(mesh)
    grid = opts.grid(m)
    timings = {}
    if opts.propagation == "solid-angle":
        seeds_of, propagate_of = ((propagate_tensor.tensor_seeds, propagate_tensor.propagate_tensor)
                                  if summary == "tensor" else (solid_angle.area_seeds, solid_angle.propagate))
        t0 = time.perf_counter()
        vertices = grid_vertices(grid, m)
        seeds = seeds_of(grid, vertices, m.faces, opts.two_sided)
        t1 = time.perf_counter()
        receivers = propagate_visibility.COMPOSITION_RECEIVERS.get(composition)
        if receivers is not None:
            own = (own_cell.own_cell_sums(grid, vertices, m.faces, opts.two_sided)
                   if composition in OWN_CELL_COMPOSITIONS else None)
            field = propagate_visibility.propagate_visibility(seeds, grid.cell_size, receivers, own)
        else:
            field = propagate_of(seeds, grid.cell_size, composition=composition)
        data = solid_angle.encode(field)
        t2 = time.perf_counter()
        timings.update(voxelize=t1 - t0, sweep=t2 - t1, encode=0.0, total=t2 - t0)
        settings = opts.metadata(m, "reference")
        if summary != "tensor":
            settings["summary"] = summary
        if composition != "bands":  # the options' own, or a prototype's
            settings["composition"] = composition
        return AOVolume(data=data.astype(np.float32), bounds=grid.bounds.copy(),
                        settings=settings, octants=None, timings=timings)
    t0 = time.perf_counter()
    seeds, _covered = voxelize(grid, grid_vertices(grid, m), m.faces, face_normals(m), opts.two_sided)
    t1 = time.perf_counter()
    swept = sweep(seeds, opts.combine, opts.exclude_self)
    t2 = time.perf_counter()
    data = encode(swept)
    t3 = time.perf_counter()
    timings.update(voxelize=t1 - t0, sweep=t2 - t1, encode=t3 - t2)
    settings = opts.metadata(m, "reference")
    field = None
    if opts.distance:
        closed = is_closed(m)
        field = distance_field(grid, grid_vertices(grid, m), m.faces, closed)["distance"].astype(np.float32)
        timings["distance"] = time.perf_counter() - t3
        settings["distance"] = distance_settings(grid, closed)
    timings["total"] = sum(timings.values())
    return AOVolume(data=data.astype(np.float32), bounds=grid.bounds.copy(), settings=settings,
                    octants=swept.astype(np.float32) if opts.keep_octants else None, timings=timings,
                    distance=field)
