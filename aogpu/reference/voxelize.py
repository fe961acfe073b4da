"""Reference voxeliser: an exact, closed triangle/box overlap test per candidate cell, float64.

Mirrors ``shaders/bake/voxelize_common.glsl`` (same separating axes, same closed
comparisons) but checks every cell of each triangle's box instead of rasterising, so it
shares no scheduling with the GPU path.
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid, N_OCTANTS, OCTANT_SIGNS

_INV_SQRT3 = 1.0 / np.sqrt(3.0)
_MAX_PAIRS = 1 << 21  # (triangle, cell) candidate pairs tested at once


def octant_seeds(normals: np.ndarray, two_sided: bool = False) -> np.ndarray:
    """Seeds (F, 8) of unit normals (F, 3): ``max(0, n . s_o) / sqrt(3)``, or ``|n . s_o| / sqrt(3)``."""
    d = np.asarray(normals, dtype=np.float64) @ OCTANT_SIGNS.T * _INV_SQRT3
    return np.abs(d) if two_sided else np.maximum(d, 0.0)


def triangles_touch_boxes(tri: np.ndarray, centers: np.ndarray, half: float = 0.5) -> np.ndarray:
    """Closed overlap of triangles (P, 3, 3) with cubes of half-size ``half`` at ``centers`` (P, 3)."""
    v = np.asarray(tri, dtype=np.float64) - np.asarray(centers, dtype=np.float64)[:, None, :]
    ok = np.all(v.min(axis=1) <= half, axis=1) & np.all(v.max(axis=1) >= -half, axis=1)
    e = [v[:, 1] - v[:, 0], v[:, 2] - v[:, 1], v[:, 0] - v[:, 2]]
    n = np.cross(e[0], -e[2])
    r = half * np.abs(n).sum(axis=1)
    ok &= np.abs(np.einsum("pc,pc->p", n, v[:, 0])) <= r
    for edge in e:
        for axis in range(3):
            unit = np.zeros(3)
            unit[axis] = 1.0
            a = np.cross(unit, edge)
            p = np.einsum("pc,pkc->pk", a, v)
            r = half * np.abs(a).sum(axis=1)
            ok &= ~((p.min(axis=1) > r) | (p.max(axis=1) < -r))
    return ok


def candidate_pairs(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray,
                    half: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Every (flat cell index, triangle index) pair whose closed overlap test passes, int64.

    ``grid_vertices`` (V, 3) in grid coordinates, ``faces`` (F, 3); ``half`` as in
    :func:`voxelize`. Flat index ``(z * ny + y) * nx + x``.
    """
    nx, ny, nz = grid.resolution
    res = np.array([nx, ny, nz])
    tri = np.asarray(grid_vertices, dtype=np.float64)[faces]
    pad = half - 0.5
    lo = np.ceil(tri.min(axis=1) - pad).astype(np.int64) - 1
    hi = np.floor(tri.max(axis=1) + pad).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, res - 1)
    counts = np.prod(np.maximum(hi - lo + 1, 0), axis=1)
    cells_out, tris_out = [], []
    start = 0
    while start < len(tri):
        # Take triangles until the chunk holds about _MAX_PAIRS candidate cells.
        cum = np.cumsum(counts[start:])
        stop = start + max(1, int(np.searchsorted(cum, _MAX_PAIRS, side="right")))
        idx = np.arange(start, stop)
        c = counts[idx]
        pair_tri = np.repeat(idx, c)
        if len(pair_tri):
            local = np.arange(len(pair_tri)) - np.repeat(np.cumsum(c) - c, c)
            ext = (hi - lo + 1)[pair_tri]
            off = np.stack([local % ext[:, 0], (local // ext[:, 0]) % ext[:, 1],
                            local // (ext[:, 0] * ext[:, 1])], axis=1)
            cell = lo[pair_tri] + off
            hit = triangles_touch_boxes(tri[pair_tri], cell + 0.5, half)
            cell, pt = cell[hit], pair_tri[hit]
            cells_out.append((cell[:, 2] * ny + cell[:, 1]) * nx + cell[:, 0])
            tris_out.append(pt)
        start = stop
    if not cells_out:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(cells_out), np.concatenate(tris_out)


def voxelize(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
             two_sided: bool = False, half: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Seeds (8, nz, ny, nx) float64 and coverage (nz, ny, nx) bool.

    ``grid_vertices`` (V, 3) are in grid coordinates, ``faces`` (F, 3) and ``normals`` (F, 3)
    unit face normals in mesh space. ``half`` is the half-size of the tested box: 0.5 is the
    cell; tests pass 0.5 -/+ a margin to bracket the GPU's float32 rounding.
    """
    nx, ny, nz = grid.resolution
    face_seeds = octant_seeds(normals, two_sided)
    flat, pt = candidate_pairs(grid, grid_vertices, faces, half)
    seeds = np.zeros((N_OCTANTS, nz * ny * nx))
    covered = np.zeros(nz * ny * nx, dtype=bool)
    covered[flat] = True
    for o in range(N_OCTANTS):
        np.maximum.at(seeds[o], flat, face_seeds[pt, o])
    return seeds.reshape((N_OCTANTS, nz, ny, nx)), covered.reshape((nz, ny, nx))
