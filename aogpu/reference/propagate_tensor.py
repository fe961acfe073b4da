"""The solid-angle propagation with each cell's surface summarised by its *area tensor*: what
the GPU bakes since stop 25 (``solid_angle_seeds.comp``, ``solid_angle_scatter.comp``), mirrored
here in numpy. The per-axis parts it replaced (:func:`.propagate.area_seeds`, the reference's
``summary="axes"``) stay, to compare.

Why. :func:`.propagate.area_seeds` keeps, per axis, the positive and negative parts of the
clipped area vectors. Where a cell holds surface facing both ways (the two sides of a thin
sheet, both sides of a closed part once cells are pooled) only ``min(P+, P-)`` per axis is
left of it, and :func:`.propagate.axes_facing` sees that through ``sum_a |k_a|``: a sheet
``a`` then projects ``sum_a |a_a| |w_a|`` toward ``w`` instead of ``|a . w|``, up to sqrt(3)
too much and 1.5x on average over orientations. Two-sided foliage (plant2: every leaf is
two coincident faces) is the worst case.

What. Per cell, every clipped part ``a`` (area vector, grid units like the rest of the cell)
adds ``S += |a|`` and ``T += a a^T / |a|``; the cell also keeps the net area vector, the area
and the area moment. The absolute mesh-unit area the cell projects toward ``w`` is
``sum |a . v|`` with ``v = face * w`` (``face`` the cell's face areas), bounded by
Cauchy-Schwarz, ``sqrt(S v^T T v)``, with equality for any set of parallel parts (one plane,
or the two sides of a sheet). Front and back are ``(P -+ net . v) / 2``. S and T pool like
areas (in units of the coarser face), so coarse cells keep the bound, and every channel is a
bounded grid-unit quantity, as the GPU's fixed-point sums need. Everything else (bands,
kernel, composition, encoding) is :mod:`.propagate`'s.

Measured in BENCHMARKS.md ("The area-tensor summary", "Stop 25").
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid
from .propagate import _MAX_PAIRS, clip_to_cells, pool, propagate
from .voxelize import candidate_pairs

#: Channels per cell: net area vector (0:3) and area (3); the diagonal of T (4:7) and S (7);
#: T's xy, xz and yz (8:11) and 0; area times centroid (12:15) and 0. All in grid units of the
#: level (areas in units of its cell's face), like :func:`.propagate.area_seeds`.
TENSOR_CHANNELS = 16
_MOMENT = slice(12, 15)


def tensor_seeds(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray, two_sided: bool = False) -> np.ndarray:
    """Level 0, (nz, ny, nx, 16) float64 (layout :data:`TENSOR_CHANNELS`), over the same
    (cell, triangle) pairs and clipped parts as :func:`.propagate.area_seeds`. ``two_sided``
    counts every part as two coincident faces, ``a`` and ``-a``: no net area, S and T twice."""
    nx, ny, nz = grid.resolution
    tri = np.asarray(grid_vertices, dtype=np.float64)[faces]
    flat_all, pt_all = candidate_pairs(grid, grid_vertices, faces)
    out = np.zeros((nz * ny * nx, TENSOR_CHANNELS))
    for start in range(0, len(flat_all), _MAX_PAIRS):
        flat, pt = flat_all[start:start + _MAX_PAIRS], pt_all[start:start + _MAX_PAIRS]
        cell = np.stack([flat % nx, (flat // nx) % ny, flat // (nx * ny)], axis=1)
        a, area, centroid = clip_to_cells(tri[pt], cell.astype(np.float64),  # a: area vectors
                                          cell == np.array([nx, ny, nz]) - 1)
        s = np.linalg.norm(a, axis=1)
        inv = np.where(s > 0.0, 1.0 / np.where(s > 0.0, s, 1.0), 0.0)
        values = np.zeros((len(flat), TENSOR_CHANNELS))
        values[:, 0:3] = a
        values[:, 3] = area
        values[:, 4:7] = a * a * inv[:, None]
        values[:, 7] = s
        values[:, 8] = a[:, 0] * a[:, 1] * inv
        values[:, 9] = a[:, 0] * a[:, 2] * inv
        values[:, 10] = a[:, 1] * a[:, 2] * inv
        values[:, _MOMENT] = area[:, None] * (centroid - cell)
        if two_sided:
            values[:, 0:3] = 0.0
            values[:, 4:12] *= 2.0
        np.add.at(out, flat, values)
    return out.reshape((nz, ny, nx, TENSOR_CHANNELS))


def pool_tensor(level: np.ndarray) -> np.ndarray:
    """The next level, by :func:`.propagate.pool`: areas, S and T in the coarse face's units,
    moments about the coarse corner."""
    return pool(level, scaled=slice(0, 12), moment=_MOMENT)


def projected_area(values: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``sqrt(S u^T T u)`` (P,): the bound on ``sum |a . u|`` over the parts of sources
    ``values`` (P, 16), for vectors ``u`` (P, 3) (any length: it scales with |u|)."""
    t_diag, s, t_off = values[:, 4:7], values[:, 7], values[:, 8:11]
    q = (t_diag * u * u).sum(axis=1) + 2.0 * (t_off[:, 0] * u[:, 0] * u[:, 1] + t_off[:, 1] * u[:, 0] * u[:, 2]
                                              + t_off[:, 2] * u[:, 1] * u[:, 2])
    return np.sqrt(np.maximum(s * q, 0.0))


def tensor_facing(values: np.ndarray, k: np.ndarray, w: np.ndarray, den: np.ndarray, face: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Front and back solid angle (P,) for :func:`.propagate.level_sum`: the net area's
    projection as in :func:`.propagate.axes_facing`, the absolute one from the tensor seen
    through ``face * w`` (``den`` averaged over the axes; the cells are near-cubic), never
    below the net."""
    net = (k * values[:, 0:3]).sum(axis=1)
    both = np.maximum(projected_area(values, face * w) / den.mean(axis=1), np.abs(net))
    return 0.5 * (both - net), 0.5 * (both + net)


def propagate_tensor(seeds: np.ndarray, cell_size: np.ndarray, composition: str = "bands") -> np.ndarray:
    """:func:`.propagate.propagate` over :func:`tensor_seeds`: (nz, ny, nx, 20)."""
    return propagate(seeds, cell_size, pool=pool_tensor, composition=composition, facing=tensor_facing,
                     moment=_MOMENT)
