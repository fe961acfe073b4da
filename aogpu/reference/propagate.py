"""Reference solid-angle propagation (numpy, float64): clipped-area seeds, the pyramid, the sum
over taps and the encoding, like ``shaders/bake/solid_angle_*.comp`` (which scatter each source
over the same (receiver, source) pairs instead of gathering them).
The method is described in :mod:`aogpu.solid_angle`."""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..grid import DIRECTION_EPSILON, Grid
from ..solid_angle import (OCTANT_SR, REG, TIE, band_weight, cell_faces, fade_mask, kernel_cells, level_shapes,
                           tap_table, top_taps)
from .voxelize import candidate_pairs

_MAX_PAIRS = 1 << 20
_MAX_VERTS = 9  # a triangle clipped by a box has at most 9 corners


def clip_by(poly: np.ndarray, count: np.ndarray, dist: np.ndarray, inside: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """One Sutherland-Hodgman step: polygons (P, V, 3) with ``count`` (P,) corners clipped to
    one plane, ``dist`` (P, V) each corner's signed distance to it and ``inside`` (P, V) the
    corners kept (the caller decides whether the plane itself is in); the same shapes, at most
    V corners each."""
    n, max_verts = poly.shape[:2]
    rows = np.arange(n)
    new = np.zeros_like(poly)
    new_count = np.zeros(n, dtype=np.int64)
    for i in range(max_verts):
        valid = i < count
        j = np.where(i + 1 < count, i + 1, 0)
        a, b = poly[:, i], poly[rows, j]
        da, db = dist[:, i], dist[rows, j]
        keep = valid & inside[:, i]
        slot = np.minimum(new_count, max_verts - 1)
        new[rows, slot] = np.where(keep[:, None], a, new[rows, slot])
        new_count += keep
        cross = valid & (inside[:, i] != inside[rows, j])
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(cross, da / np.where(cross, da - db, 1.0), 0.0)
        point = a + t[:, None] * (b - a)
        slot = np.minimum(new_count, max_verts - 1)
        new[rows, slot] = np.where(cross[:, None], point, new[rows, slot])
        new_count += cross
    return new, np.minimum(new_count, max_verts)


def clip_polygons(tri: np.ndarray, lo: np.ndarray, closed_top: Optional[np.ndarray] = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (P, 3, 3) clipped to the unit cells with low corners ``lo`` (P, 3), grid
    coordinates: the polygons' corners (P, 9, 3) and counts (P,) (Sutherland-Hodgman against
    the six faces, like ``clipped`` in ``solid_angle_seeds.comp``). Cells are half-open,
    ``[lo, lo + 1)``, so a polygon in the plane between two cells is the upper one's alone;
    ``closed_top`` (P, 3) bool closes a cell's top face on an axis (the grid's last cell, which
    keeps what lies on the grid's top face)."""
    n = len(tri)
    poly = np.zeros((n, _MAX_VERTS, 3))
    poly[:, :3] = tri
    count = np.full(n, 3)
    closed_top = np.zeros((n, 3), dtype=bool) if closed_top is None else np.asarray(closed_top, dtype=bool)
    for axis in range(3):
        for side in (0, 1):
            plane = lo[:, axis] + side
            dist = (poly[:, :, axis] - plane[:, None]) * (1.0 if side == 0 else -1.0)  # > 0 inside
            inside = (dist >= 0.0) if side == 0 else np.where(closed_top[:, axis, None], dist >= 0.0, dist > 0.0)
            poly, count = clip_by(poly, count, dist, inside)
    return poly, count


def clip_to_cells(tri: np.ndarray, lo: np.ndarray, closed_top: Optional[np.ndarray] = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`clip_polygons`' polygons as area vectors (P, 3), areas (P,) and centroids (P, 3)
    (grid coordinates; an empty polygon's centroid is its cell's centre)."""
    n = len(tri)
    poly, count = clip_polygons(tri, lo, closed_top)
    area_vec = np.zeros((n, 3))
    area = np.zeros(n)
    moment = np.zeros((n, 3))
    for i in range(1, _MAX_VERTS - 1):
        ok = (i + 1) < count
        c = 0.5 * np.cross(poly[:, i] - poly[:, 0], poly[:, i + 1] - poly[:, 0])
        c = np.where(ok[:, None], c, 0.0)
        a = np.linalg.norm(c, axis=1)
        area_vec += c
        area += a
        moment += a[:, None] * (poly[:, 0] + poly[:, i] + poly[:, i + 1]) / 3.0
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = np.where(area[:, None] > 0.0, moment / np.where(area > 0.0, area, 1.0)[:, None], lo + 0.5)
    return area_vec, area, centroid


def area_seeds(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray, two_sided: bool = False) -> np.ndarray:
    """Level 0 of the pyramid, (nz, ny, nx, 12) float64: per cell ``(P+ xyz, A)``, ``(P- xyz, 0)``,
    ``(M xyz, 0)``, summed over the triangles' parts inside the cell. ``P+``/``P-`` are the
    positive/negative parts of each clipped area vector (grid units: the cell's face is 1;
    ``two_sided``: both are its absolute value), ``A`` the clipped area, ``M`` the area times
    the centroid measured from the cell's low corner."""
    nx, ny, nz = grid.resolution
    tri = np.asarray(grid_vertices, dtype=np.float64)[faces]
    flat_all, pt_all = candidate_pairs(grid, grid_vertices, faces)  # the voxeliser's cells
    out = np.zeros((nz * ny * nx, 12))
    for start in range(0, len(flat_all), _MAX_PAIRS):  # clipped polygons: bounded memory
        flat, pt = flat_all[start:start + _MAX_PAIRS], pt_all[start:start + _MAX_PAIRS]
        cell = np.stack([flat % nx, (flat // nx) % ny, flat // (nx * ny)], axis=1)
        vec, area, centroid = clip_to_cells(tri[pt], cell.astype(np.float64), cell == np.array([nx, ny, nz]) - 1)
        pos, neg = (np.abs(vec), np.abs(vec)) if two_sided else (np.maximum(vec, 0.0), np.maximum(-vec, 0.0))
        values = np.zeros((len(flat), 12))
        values[:, 0:3] = pos
        values[:, 3] = area
        values[:, 4:7] = neg
        values[:, 8:11] = area[:, None] * (centroid - cell)
        np.add.at(out, flat, values)
    return out.reshape((nz, ny, nx, 12))


def pool(level: np.ndarray, scaled: slice = slice(0, 8), moment: slice = slice(8, 11)) -> np.ndarray:
    """The next pyramid level (ceil halves of each axis, missing children 0): the channels
    ``scaled`` (areas, channel 3 among them) in units of the coarse face (sum / 4), the area
    moments ``moment`` about the coarse corner in coarse cells; the rest stay 0. The defaults
    are :func:`area_seeds`' layout."""
    nz, ny, nx = level.shape[:3]
    padded = np.pad(level, ((0, nz % 2), (0, ny % 2), (0, nx % 2), (0, 0)))
    out = np.zeros(((nz + 1) // 2, (ny + 1) // 2, (nx + 1) // 2, level.shape[-1]))
    for cz in (0, 1):
        for cy in (0, 1):
            for cx in (0, 1):
                child = padded[cz::2, cy::2, cx::2]
                shift = np.array([cx, cy, cz], dtype=np.float64)
                out[..., scaled] += child[..., scaled] * 0.25
                out[..., moment] += (child[..., moment] + child[..., 3:4] * shift) * 0.125
    return out


#: Channels of a level's result per cell: the front- and back-facing solid angle per octant
#: (F_0..7, B_0..7, in steradians) and the solid-angle-weighted direction D (xyz, then 0).
RESULT_CHANNELS = 20


def axes_facing(values: np.ndarray, k: np.ndarray, w: np.ndarray, den: np.ndarray, face: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Unweighted front and back solid angle (P,) of sources summarised by :func:`area_seeds`'
    ``values`` (P, 12) at offsets ``w`` (P, 3) in the cell's unit of length: the net area vector's projection,
    plus each axis' both-sided part ``min(P+, P-)`` seen through ``|k|`` (``k`` (P, 3) the
    per-axis kernel, ``den`` its regularised ``r^3`` per axis, ``face`` the cell's faces)."""
    pos, neg = values[:, 0:3], values[:, 4:7]
    kd = (k * (pos - neg)).sum(axis=1)
    km = (np.abs(k) * np.minimum(pos, neg)).sum(axis=1)
    return np.maximum(0.0, -kd) + km, np.maximum(0.0, kd) + km


def level_sum(src: np.ndarray, cell: np.ndarray, face0: np.ndarray, rec_shape: tuple, ratio: int,
              kind: str, facing=axes_facing, moment: slice = slice(8, 11), fade: str = "whole") -> np.ndarray:
    """One level's part (nz, ny, nx, 20) at the cell centres of the receiver grid ``rec_shape``
    from the sources of level array ``src`` (cells ``cell`` in any unit of length:
    :func:`propagate` passes :func:`aogpu.solid_angle.kernel_cells`'; receivers ``ratio`` times
    finer): per octant of the direction toward the source (bit 0 x, 1 y, 2 z set where
    that component is positive), the solid angle of the surface facing the receiver (F) and
    facing away (B), and D. ``kind`` picks the band weight; the top level takes every source.
    ``facing`` turns a source's summary into its front and back solid angle (:func:`axes_facing`
    for :func:`area_seeds`' layout); ``moment`` is where that layout keeps ``A * centroid``.
    ``fade`` (``"whole"``, ``"inner"`` or ``"outer"``, :func:`aogpu.solid_angle.fade_mask`) keeps
    only the sources in that fade of the band (the prototype composition ``"zones"``)."""
    sz, sy, sx = src.shape[:3]
    table, start = top_taps(src.shape[:3]) if kind == "top" else tap_table(ratio)
    tables = {p: table[start[p]:start[p + 1]] for p in range(8)}
    area, mom = src[..., 3], src[..., moment]
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = np.where(area[..., None] > 0.0, mom / np.where(area > 0.0, area, 1.0)[..., None], 0.5)
    face = cell_faces(cell)
    nz, ny, nx = rec_shape
    out = np.zeros((nz, ny, nx, RESULT_CHANNELS))
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    rec = np.stack([x, y, z], -1)
    parity = (rec[..., 0] % ratio) + 2 * (rec[..., 1] % ratio) + 4 * (rec[..., 2] % ratio) if ratio == 2 \
        else np.zeros(rec_shape, dtype=np.int64)
    parent = rec // ratio
    centre = (rec + 0.5) / ratio  # receiver centre in source cells
    for p in range(8):
        sel = parity == p
        if not sel.any():
            continue
        par, cen = parent[sel], centre[sel]
        acc = np.zeros((len(par), RESULT_CHANNELS))
        for t in tables[p]:
            j = par + t
            inside = np.all((j >= 0) & (j < np.array([sx, sy, sz])), axis=1)
            if not inside.any():
                continue
            jj = j[inside]
            a = area[jj[:, 2], jj[:, 1], jj[:, 0]]
            live = a > 0.0
            if not live.any():
                continue
            rows = np.nonzero(inside)[0][live]
            jj = jj[live]
            c = centroid[jj[:, 2], jj[:, 1], jj[:, 0]]
            offset = jj + c - cen[rows]                      # in source cells
            rho = np.sqrt((offset * offset).sum(axis=1))
            weight = band_weight(rho, kind) * fade_mask(rho, fade)
            w = offset * cell                                 # the cell's unit
            r2 = (w * w).sum(axis=1)
            den = (r2[:, None] + REG * face0) ** 1.5
            k = face * w / den
            front, back = facing(src[jj[:, 2], jj[:, 1], jj[:, 0]], k, w, den, face)
            # One cell covers at most its octant (and the GPU's fixed-point sums stay bounded).
            front = np.minimum(front * weight, OCTANT_SR)
            back = np.minimum(back * weight, OCTANT_SR)
            # Octant of the direction toward the source; within TIE of a boundary plane the
            # octants that meet there share it equally (as the shader, so rounding can't pick).
            tie = np.abs(offset) < TIE
            for o in range(8):
                bits = np.array([(o >> ax) & 1 for ax in range(3)], dtype=bool)
                share = np.prod(np.where(tie, 0.5, np.where((w > 0) == bits, 1.0, 0.0)), axis=1)
                acc[rows, o] += front * share
                acc[rows, 8 + o] += back * share
            # A source centred on the receiver (w = 0) subtends nothing here (k = 0): no NaN.
            acc[rows, 16:19] += w / np.sqrt(np.maximum(r2, 1e-30))[:, None] * (0.5 * (front + back))[:, None]
        out[sel] = acc
    return out


def compose(part: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """One level's part over the coarser levels' result: per octant, F and B as fractions of
    the octant combine like independent occluders, ``1 - (1 - a)(1 - b)``; D adds."""
    a = np.minimum(part[..., :16] / OCTANT_SR, 1.0)
    b = np.minimum(acc[..., :16] / OCTANT_SR, 1.0)
    out = part + acc
    out[..., :16] = (1.0 - (1.0 - a) * (1.0 - b)) * OCTANT_SR
    return out


def upsample(coarse: np.ndarray, shape: tuple) -> np.ndarray:
    """Cell-centred trilinear upsampling by 2 (clamped at the edges) of (z, y, x, C) to ``shape``."""
    out = coarse
    for axis, n in enumerate(shape):
        nc = out.shape[axis]
        f = (np.arange(n) + 0.5) * 0.5 - 0.5
        i0 = np.floor(f).astype(np.int64)
        frac = f - i0
        a = np.take(out, np.clip(i0, 0, nc - 1), axis=axis)
        b = np.take(out, np.clip(i0 + 1, 0, nc - 1), axis=axis)
        sh = [1] * out.ndim
        sh[axis] = n
        out = a + (b - a) * frac.reshape(sh)
    return out


#: How the levels' parts are composed: ``"bands"`` (what the GPU bakes) composes each level's
#: band over the coarser ones; ``"zones"`` (numpy-only prototype) first adds the two fades that
#: weigh the same surfaces (:data:`aogpu.solid_angle.FADES`) and composes the zones.
COMPOSITIONS = ("bands", "zones")


def propagate(seeds: np.ndarray, cell_size: np.ndarray, pool=pool, composition: str = "bands",
              **summary) -> np.ndarray:
    """The composed result (nz, ny, nx, 20) at every cell of level-0 seeds (nz, ny, nx, 12):
    the top level first, each finer level composed over the upsampled coarser result.
    ``pool`` and ``summary`` (``facing``, ``moment`` of :func:`level_sum`) are for other
    summaries of a cell's surface than :func:`area_seeds`' (:mod:`.propagate_tensor`);
    ``composition`` is one of :data:`COMPOSITIONS`."""
    if composition not in COMPOSITIONS:
        raise ValueError(f"composition must be one of {', '.join(COMPOSITIONS)}, not {composition!r}")
    cell = kernel_cells(cell_size)  # as the GPU: float64 underflows too, at 1e-300
    face0 = cell_faces(cell)
    shapes = level_shapes(seeds.shape[:3])
    levels = [np.asarray(seeds, dtype=np.float64)]
    for _ in shapes[1:]:
        levels.append(pool(levels[-1]))
    top = len(levels) - 1
    if composition == "zones":
        return _compose_zones(levels, shapes, cell, face0, summary)
    acc = None
    for lvl in range(top, 0, -1):
        part = level_sum(levels[lvl], cell * 2 ** lvl, face0, shapes[lvl - 1], 2, "top" if lvl == top else "middle",
                         **summary)
        acc = part if acc is None else compose(part, upsample(acc, shapes[lvl - 1]))
    first = level_sum(levels[0], cell, face0, shapes[0], 1, "top" if top == 0 else "first", **summary)
    return first if acc is None else compose(first, acc)


def _compose_zones(levels: list, shapes: list, cell: np.ndarray, face0: np.ndarray, summary: dict) -> np.ndarray:
    """:func:`propagate` with ``composition="zones"``.

    A source ``r`` fine cells from a receiver is weighed by two adjacent levels, whose weights
    sum to one (the outer fade of the finer, the inner fade of the coarser). Composed as two
    independent occluders, ``1 - (1 - p a)(1 - (1 - p) a)``, the same surface loses
    ``p (1 - p) a^2`` of its octant share ``a`` to itself. Here each zone, the outer fade of level l
    plus the inner fade of level l + 1 (upsampled to level l's receivers), is summed first;
    the zones, the core inside level 0's NEAR and the top's core beyond its NEAR, are composed
    from the top down."""
    top = len(levels) - 1
    if top == 0:
        return level_sum(levels[0], cell, face0, shapes[0], 1, "top", **summary)
    acc = None
    pending = None  # the inner fade of the level above, on the current level's receivers
    for lvl in range(top, -1, -1):
        ratio = 1 if lvl == 0 else 2
        rec = shapes[lvl - 1] if lvl else shapes[0]
        kind = "top" if lvl == top else ("first" if lvl == 0 else "middle")
        args = (levels[lvl], cell * 2 ** lvl, face0, rec, ratio, kind)
        inner = level_sum(*args, fade="inner", **summary)
        outer = level_sum(*args, fade="outer", **summary)
        if lvl == top:
            acc = outer  # the top's weight is 1 beyond NEAR: the far core
        else:
            # Level l >= 1 has its receivers on level l - 1's grid, like the level above's
            # result, which lies on level l's and is upsampled; level 1's lie on level 0's.
            near_up = pending if lvl == 0 else upsample(pending, rec)
            acc_up = acc if lvl == 0 else upsample(acc, rec)
            acc = compose(outer + near_up, acc_up)
        pending = inner
    return compose(pending, acc)  # level 0 inside NEAR, at weight 1: the near core


def encode(field: np.ndarray) -> np.ndarray:
    """The composed result (nz, ny, nx, 20) to the stored ``(D_hat * W, W)``: per octant the
    larger of front and back (a closed occluder shows both, an open sheet one, and a receiver
    inside a closed mesh sees back faces all round), ``W`` their sum over ``4 pi``."""
    v = np.minimum(np.maximum(field[..., 0:8], field[..., 8:16]), OCTANT_SR)
    w = np.clip(v.sum(axis=-1) / (4.0 * np.pi), 0.0, 1.0)
    d = field[..., 16:19]
    length = np.linalg.norm(d, axis=-1)
    xyz = d * (w / np.maximum(length, DIRECTION_EPSILON))[..., None]
    return np.concatenate([xyz, w[..., None]], axis=-1)
