"""``aogpu bench distance``: the distance field's accuracy and cost, as Markdown tables.

Accuracy at every cell centre of the bake's grid, in units of the smallest cell edge:

* the field against the exact distance to the mesh surface (``native_distance.c``: exact
  point-triangle distances, binned), for the refined field and for the distance to the
  nearest occupied cell's centre it starts from;
* the propagation's nearest occupied cell against the exact Euclidean distance transform of
  the same occupancy (the same exact query with each occupied centre as a point);
* for closed meshes, the sign against the winding number (``aogpu.groundtruth``) at every
  cell more than one cell from the surface.

Cost: the GPU stage on the voxeliser's coverage against the occlusion sweep of the same
bake, medians of interleaved runs, with the device's GL_RENDERER.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .. import distance as ds
from ..gl.context import Context
from ..groundtruth import winding_numbers
from ..mesh import load_mesh
from ..options import BakeOptions
from ..sweep import choose_method, sweep
from ..voxelize import occupied_box, upload, voxelize
from .native import native_distance


def cell_centres(grid) -> np.ndarray:
    nx, ny, nz = grid.resolution
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return grid.bounds[0] + (np.stack([x, y, z], -1).reshape(-1, 3) + 0.5) * grid.cell_size


def measure(ctx: Context, path: Path, resolution: int, repeats: int = 5) -> dict:
    """One mesh at one resolution: the accuracy figures and the stage medians (ms)."""
    exact_distance = native_distance()
    if exact_distance is None:
        raise RuntimeError("aogpu bench distance needs a C compiler for its exact ground truth (cc or gcc)")
    mesh = load_mesh(path)
    opts = BakeOptions(resolution=resolution)
    grid = opts.grid(mesh)
    closed = ds.is_closed(mesh)
    method = choose_method(ctx)
    cols = upload(ctx, grid, mesh, "columns")
    cov = voxelize(ctx, grid, cols)
    extra = ds.upload_distance(ctx, grid, mesh, closed)
    box = occupied_box(grid, mesh)
    t_sweep, t_dist = [], []
    result = None
    try:
        for i in range(repeats + 1):  # the first run compiles
            ctx.gl.finish()
            t0 = time.perf_counter()
            swept = sweep(ctx, grid, cov.seeds, opts.combine, occupied=box, method=method,
                          exclude_self=opts.exclude_self)
            ctx.gl.finish()
            t1 = time.perf_counter()
            if result is not None:
                result.release()
            result = ds.distance(ctx, grid, cols, cov.covered, extra, method, box)  # as a bake runs it
            ctx.gl.finish()
            t2 = time.perf_counter()
            swept.release()
            if i:
                t_sweep.append(t1 - t0)
                t_dist.append(t2 - t1)
        out = ds.read_distance(grid, result, everything=True)
        covered = np.frombuffer(cov.covered.read(), np.uint32).reshape(grid.shape) != 0
    finally:
        for r in (result, extra, cov, cols):
            if r is not None:
                r.release()

    unit = float(np.min(grid.cell_size))
    centres = cell_centres(grid)
    exact = exact_distance(mesh.triangles, centres).reshape(grid.shape)
    field = out["distance"].astype(np.float64)
    err = (np.abs(field) - exact) / unit
    # the occupancy distance the propagation found, and the exact transform of the occupancy
    nearest = out["nearest_cell"].ravel()
    nx, ny, _ = grid.resolution
    q = np.stack([nearest % nx, (nearest // nx) % ny, nearest // (nx * ny)], -1)
    q_centres = grid.bounds[0] + (q + 0.5) * grid.cell_size
    occ_dist = np.linalg.norm(centres - q_centres, axis=1).reshape(grid.shape)
    occ_err = (occ_dist - exact) / unit
    occupied_pts = centres[covered.ravel()]
    as_points = np.repeat(occupied_pts[:, None, :], 3, axis=1)
    edt = exact_distance(as_points, centres).reshape(grid.shape)
    dan = (occ_dist - edt) / unit
    row = {
        "mesh": path.stem, "resolution": resolution, "faces": len(mesh.faces), "closed": closed,
        "mean": float(np.abs(err).mean()), "max": float(np.abs(err).max()), "under": float(err.min()),
        "occ_mean": float(np.abs(occ_err).mean()), "occ_max": float(np.abs(occ_err).max()),
        "dan_exact": float((dan < 1e-6).mean()), "dan_mean": float(dan.mean()), "dan_max": float(dan.max()),
        "sweep_ms": 1e3 * statistics.median(t_sweep), "distance_ms": 1e3 * statistics.median(t_dist),
        "sign_cells": 0, "sign_wrong": None,
    }
    if closed:
        far = exact.ravel() > unit
        wn = winding_numbers(mesh.vertices, mesh.faces, centres[far])
        inside = wn > 0.5
        got = field.ravel()[far] < 0
        row["sign_cells"] = int(far.sum())
        row["sign_wrong"] = int((inside != got).sum())
    return row


def to_markdown(rows: Sequence[dict], renderer: str, repeats: int) -> str:
    lines = [
        f"Device: {renderer}. Errors in cells (the smallest cell edge) at every cell centre; times are "
        f"medians of {repeats} interleaved runs.",
        "",
        "| mesh | grid | faces | vs surface: mean / max | before refine: mean / max | Danielsson vs exact EDT: "
        "exact cells, mean / max | sign wrong (cells > 1 cell out) | occlusion sweep ms | distance stage ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sign = f"{r['sign_wrong']} of {r['sign_cells']}" if r["closed"] else "open: unsigned"
        lines.append(
            f"| {r['mesh']} | {r['resolution']}³ | {r['faces']} | {r['mean']:.3f} / {r['max']:.3f} | "
            f"{r['occ_mean']:.3f} / {r['occ_max']:.3f} | {100 * r['dan_exact']:.2f}%, {r['dan_mean']:.4f} / "
            f"{r['dan_max']:.3f} | {sign} | {r['sweep_ms']:.2f} | {r['distance_ms']:.2f} |")
    return "\n".join(lines)


def main(meshes: Sequence[Path], resolutions: Sequence[int] = (32, 64), repeats: int = 5,
         backend: Optional[str] = None) -> str:
    with Context(backend) as ctx:
        rows = []
        for r in resolutions:
            for m in meshes:
                rows.append(measure(ctx, Path(m), r, repeats))
                print(f"{Path(m).stem} {r}: done", file=sys.stderr, flush=True)  # progress: the run is long
        return to_markdown(rows, ctx.renderer, repeats)
