"""The solid angle of each cell's own surface, exact: the numpy mirror of the GPU's
``composition="visibility-finer-own"`` (``solid_angle_own.glsl`` in the seeds pass).

Why. Level 0 leaves a cell's own surface out of what its centre sees (a point kernel at the
surface's centroid would be singular there), and its neighbours' surface at grazing angles
adds little. Where a model's face passes close to a cell centre the whole half-sphere on that
side goes missing. fandisk's ground receivers under the model lie on its flat base face; the
cells just below it saw 0.4 sr of the 5.4 sr of front faces within three cells (BENCHMARKS.md,
"Stop 27").

What. Every (cell, triangle) part that the seeds clip (:func:`.propagate.clip_polygons`) is
clipped again by the three planes through the cell's centre, into one polygon per octant of
directions. Each polygon's solid angle at the centre is exact (Van Oosterom and Strackee, over
a fan of triangles), and so is its direction integral, the vector solid angle
``Phi = integral of omega d(omega) = 1/2 sum_i theta_i n_i`` over its edges (Arvo 1995).
Front faces only (:func:`own_cell_sums`): a receiver outside a closed surface meets them first,
and the back faces of a cell just inside a surface point out of it, into the hemisphere of a
receiver on that surface (with them, fandisk's surface receivers went from 0.069 to 0.297).
The sums are the nearest zone of :func:`.propagate_visibility.propagate_visibility`
(``own=``; ``aogpu.reference.bake(..., composition="visibility-finer-own")``). Where
``two_sided``, every face is a front face.
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid
from ..solid_angle import OCTANT_SR, kernel_cells
from .propagate import _MAX_PAIRS, clip_by, clip_polygons
from .voxelize import candidate_pairs

#: Per receiver, as the visibility prototype sums its zones: F (8), B (8), D (3), the sum of
#: (F + B) / 2 (1).
SUM_CHANNELS = 20


def clip_halfspace(poly: np.ndarray, count: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polygons (P, 9, 3) with ``count`` (P,) corners clipped to ``normal . x >= 0`` (a plane
    through the origin): the same shapes. A triangle clipped by a cube and three planes keeps
    at most 9 corners."""
    dist = poly @ np.asarray(normal, dtype=np.float64)
    return clip_by(poly, count, dist, dist >= 0.0)


def polygon_solid_angles(poly: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planar polygons (P, 9, 3) with ``count`` (P,) corners, seen from the origin: the signed
    solid angle (P,) (> 0 where the polygon's normal, by its winding, points away from the
    origin: a back face) and the vector solid angle (P, 3), oriented toward the polygon. A
    polygon with fewer than 3 corners has neither."""
    n, max_verts = poly.shape[:2]
    rows = np.arange(n)
    omega = np.zeros(n)
    for i in range(1, max_verts - 1):
        ok = (i + 1) < count
        a, b, c = poly[:, 0], poly[:, i], poly[:, i + 1]
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        num = (a * np.cross(b, c)).sum(axis=1)
        den = la * lb * lc + (a * b).sum(axis=1) * lc + (a * c).sum(axis=1) * lb + (b * c).sum(axis=1) * la
        omega += np.where(ok, 2.0 * np.arctan2(num, den), 0.0)
    vector = np.zeros((n, 3))
    for i in range(max_verts):
        ok = (i < count) & (count >= 3)
        j = np.where(i + 1 < count, i + 1, 0)
        u, v = poly[:, i], poly[rows, j]
        u = u / np.maximum(np.linalg.norm(u, axis=1), 1e-300)[:, None]
        v = v / np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]
        normal = np.cross(u, v)
        sine = np.linalg.norm(normal, axis=1)
        theta = np.arctan2(sine, (u * v).sum(axis=1))
        vector += np.where(ok[:, None], 0.5 * theta[:, None] * normal / np.maximum(sine, 1e-300)[:, None], 0.0)
    centre = poly.sum(axis=1) / np.maximum(count, 1)[:, None]
    vector *= np.where((vector * centre).sum(axis=1) < 0.0, -1.0, 1.0)[:, None]
    return omega, vector


def own_cell_sums(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray, two_sided: bool = False) -> np.ndarray:
    """Per cell of ``grid`` (cells, :data:`SUM_CHANNELS`) float64: the front-facing solid angle
    of its own surface at its centre per octant (clamped to the octant, as a source is), no
    back part, the direction sum (half of each polygon's vector solid angle, as a source adds
    ``(F + B) / 2`` along its direction) and the sum of ``(F + B) / 2`` (of the clamped F, as
    the GPU's sums derive it). ``two_sided``: every face is a front face (a face and its
    reverse, as the two-sided seeds take it: one of the two faces the centre). Mesh units (a
    solid angle has none; the cells may be anisotropic). The GPU's is
    ``solid_angle_own.glsl``."""
    nx, ny, nz = grid.resolution
    cells = nx * ny * nz
    tri_all = np.asarray(grid_vertices, dtype=np.float64)[faces]
    flat_all, pt_all = candidate_pairs(grid, grid_vertices, faces)
    size = kernel_cells(grid.cell_size)  # the cell's shape; its scale does not matter
    out = np.zeros((cells, SUM_CHANNELS))
    for start in range(0, len(flat_all), _MAX_PAIRS):  # clipped polygons: bounded memory
        flat, pt = flat_all[start:start + _MAX_PAIRS], pt_all[start:start + _MAX_PAIRS]
        cell = np.stack([flat % nx, (flat // nx) % ny, flat // (nx * ny)], axis=1).astype(np.float64)
        tri = tri_all[pt]
        poly, count = clip_polygons(tri, cell, cell == np.array([nx, ny, nz]) - 1)
        around = (poly - (cell + 0.5)[:, None, :]) * size
        # A part is planar, so it faces the centre as its triangle does, decided once from the
        # triangle's corners (> 0: a back face); in the triangle's plane (0) it is seen edge on
        # and adds nothing. Per octant piece, a sign from the fan would be rounding noise there.
        facing = np.einsum("pi,pi->p", tri[:, 0] - (cell + 0.5), np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
        counted = (facing != 0.0) if two_sided else (facing < 0.0)
        for octant in range(8):
            signs = np.array([1.0 if (octant >> axis) & 1 else -1.0 for axis in range(3)])
            part, corners = around, count
            for axis in range(3):
                part, corners = clip_halfspace(part, corners, np.eye(3)[axis] * signs[axis])
            omega, vector = polygon_solid_angles(part, corners)
            share = counted.astype(np.float64)  # front faces only (every face where two-sided)
            out[:, octant] += np.bincount(flat, np.abs(omega) * share, cells)
            for axis in range(3):
                out[:, 16 + axis] += np.bincount(flat, 0.5 * vector[:, axis] * share, cells)
    out[:, :8] = np.minimum(out[:, :8], OCTANT_SR)
    out[:, 19] = 0.5 * out[:, :8].sum(axis=1)
    return out
