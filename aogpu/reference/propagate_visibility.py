"""The solid-angle propagation's distance zones composed from near to far, each source hidden
where a nearer zone already covers the direction toward it. With ``receivers="finer"`` this is
the numpy mirror of the GPU's ``composition="visibility-finer"`` (:mod:`aogpu.propagate`,
since stop 27); the other receiver layouts are numpy-only prototypes.

Why. :func:`.propagate.propagate` composes its bands (or zones) as independent occluders,
``1 - (1 - a)(1 - b)`` per octant. For one surface seen from one side (a plate, the ground,
a wall) the zones are disjoint in angle: the near zone is the disk straight ahead, the far
zones the rings around it, and they should add. For layered surfaces (foliage) they overlap
and should not. An octant's scalar cannot tell the two apart (BENCHMARKS.md, "The area-tensor
summary", "Stop 25"); the direction of each source can.

What. Zones are those of ``composition="zones"`` (the core inside level 0's NEAR, then the outer
fade of level l with the inner fade of level l + 1, then the top's outer fade), taken nearest
first. Within a zone the parts add. Each source of a farther zone is weighed by its visibility
at the receiver, ``1 - fullness`` where its direction falls in the *cap* of the zones before it
and 1 elsewhere. The cap is centred on their direction D; its solid angle lies between that of
a uniform cap of D's mean resultant length ``R = |D| / sum((F + B) / 2)`` (``4 pi (1 - R)``,
never below the next estimate) and their front-facing solid angle as one full cap
(:data:`FULL_CAP_WEIGHT`); the fullness is their front-facing solid angle over the cap's. Front
faces, because they are what a receiver outside a closed surface meets first (what lies behind
its back faces lies behind its front faces too). The hidden parts are removed, so the zones'
sums add, and the result encodes as :func:`.propagate.encode`.

The kernel. A pooled cell's surface is spread over the cell; the point kernel at its centroid
over-states it where the cell is near (for a patch straight ahead, ``r^-3`` averaged over the
patch is ``(r^2 + tr C)^-1.5`` to second order, ``C`` the covariance of its positions). The
regulariser ``REG * face0`` gains ``VARIANCE_WEIGHT * tr C`` (in the kernels' unit squared,
:func:`aogpu.solid_angle.kernel_cells`), from a second-moment channel per axis that level 0
seeds with each cell's surface at its centroid (no spread within a fine cell: that is REG's)
and the pool carries.

The receivers. The GPU evaluates level l at the cells of level l - 1 and upsamples; here
(``receivers="fine"``) every level is evaluated at the volume's own cells, which the GPU cannot
afford (8^(l - 1) times the GPU's pairs at level l). ``receivers="levels"`` keeps the GPU's
layout: each level at its receiver grid, the nearer zones' sums averaged down to it for the
visibility, and the zones' sums upsampled and added at the end. ``receivers="finer"`` puts levels 2 and up one grid
finer than the GPU does (8x their pairs), which keeps the fine layout's accuracy; it is what
the GPU bakes as ``composition="visibility-finer"``. Measured in BENCHMARKS.md ("Stop 26",
"Stop 27").
"""

from __future__ import annotations

from typing import Iterator, Optional

import numpy as np

from ..solid_angle import (FAR, FULL_CAP_WEIGHT, OCTANT_SR, REG, TIE, VARIANCE_WEIGHT, band_weight, cell_faces,  # noqa: F401
                           fade_mask, kernel_cells, level_shapes, zones)  # (zones re-exported)
from .propagate import RESULT_CHANNELS, upsample
from .propagate_tensor import _MOMENT, TENSOR_CHANNELS, pool_tensor, tensor_facing

#: Where the receivers are: every level at the volume's cells; levels 0 and 1 there and level
#: l >= 2 at the cells of level l - 2 (one grid finer than the GPU's); or each level at the
#: GPU's grid, the cells of level l - 1.
RECEIVERS = ("fine", "finer", "levels")
#: The reference bake's compositions (``aogpu.reference.bake(..., composition=...)``) for this
#: prototype, and the receivers of each.
COMPOSITION_RECEIVERS = {"visibility": "fine", "visibility-finer": "finer", "visibility-levels": "levels",
                         "visibility-finer-own": "finer"}
#: Channels of a cell here: :data:`.propagate_tensor.TENSOR_CHANNELS`, then ``A * x_i^2`` per
#: axis (the second moment of the parts' positions about the cell's low corner, cells).
CHANNELS = TENSOR_CHANNELS + 3
_SECOND = slice(TENSOR_CHANNELS, CHANNELS)
#: Octant bits (8, 3): bit ``a`` of octant ``o`` set where the direction's component ``a`` is > 0.
_OCTANT_BITS = np.array([[(o >> a) & 1 for a in range(3)] for o in range(8)], dtype=bool)
#: Per receiver while the zones are summed: F (8), B (8), D (3), the sum of (F + B) / 2 (1).
_SUM_CHANNELS = 20


def second_moment_seeds(seeds: np.ndarray) -> np.ndarray:
    """:func:`.propagate_tensor.tensor_seeds` (nz, ny, nx, 16) with the second-moment channels
    (nz, ny, nx, :data:`CHANNELS`): each cell's surface at its centroid (``A c_i^2``)."""
    area = seeds[..., 3:4]
    centroid = np.where(area > 0.0, seeds[..., _MOMENT] / np.where(area > 0.0, area, 1.0), 0.0)
    return np.concatenate([seeds, area * centroid * centroid], axis=-1)


def pool_second_moments(level: np.ndarray) -> np.ndarray:
    """The next level: :func:`.propagate_tensor.pool_tensor`, and the second moments about the
    coarse corner in coarse cells, ``(M2 + 2 s M1 + s^2 A) / 16`` summed over the children
    (``s`` the child's shift; areas in the coarse face's units, positions halved)."""
    coarse = pool_tensor(level[..., :TENSOR_CHANNELS])
    nz, ny, nx = level.shape[:3]
    padded = np.pad(level, ((0, nz % 2), (0, ny % 2), (0, nx % 2), (0, 0)))
    second = np.zeros(coarse.shape[:3] + (3,))
    for cz in (0, 1):
        for cy in (0, 1):
            for cx in (0, 1):
                child = padded[cz::2, cy::2, cx::2]
                shift = np.array([cx, cy, cz], dtype=np.float64)
                second += (child[..., _SECOND] + 2.0 * shift * child[..., _MOMENT]
                           + shift * shift * child[..., 3:4]) / 16.0
    return np.concatenate([coarse, second], axis=-1)


def _cube(radius: float) -> np.ndarray:
    """Offsets (K, 3) int, (x, y, z), from a point's cell to every cell whose centre can lie
    within ``radius`` cells of the point."""
    r = int(np.ceil(radius)) + 1
    return np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)[:, ::-1]


def source_pairs(src: np.ndarray, lvl: int, top: int, cell0: np.ndarray, rec_shape: tuple, rec_level: int,
                 fade: str) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Level ``lvl``'s (receiver, source) pairs in ``fade`` at the receivers of grid
    ``rec_level`` (shape ``rec_shape``), one source at a time: yields the receivers' flat
    indices (P,), front and back solid angle (P,) (band-weighted, clamped to an octant), the
    offsets toward the source (P, 3) in ``cell0``'s unit and its octant shares (P, 8) (ties split as in
    :func:`.propagate.level_sum`, which this matches term by term for ``rec_level`` = ``lvl``
    - 1 or 0 and the variance weight 0)."""
    nz, ny, nx = rec_shape
    ratio = 2 ** (lvl - rec_level)
    cell = cell0 * 2 ** lvl
    face, face0 = cell_faces(cell), cell_faces(cell0)
    kind = "top" if lvl == top else ("first" if lvl == 0 else "middle")
    offsets = None if kind == "top" else _cube(FAR * ratio)
    every = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    for jz, jy, jx in np.argwhere(src[..., 3] > 0.0):
        values = src[jz, jy, jx]
        j = np.array([jx, jy, jz])
        centroid = values[_MOMENT] / values[3]
        at = (j + centroid) * ratio  # in receiver cells
        rec = every if offsets is None else np.floor(at).astype(np.int64) + offsets
        rec = rec[np.all((rec >= 0) & (rec < np.array([nx, ny, nz])), axis=1)]
        # The source's own cell is left out, as its taps do; the top level's taps take every
        # offset, 0 among them (a one-level pyramid).
        if lvl == rec_level and kind != "top":
            rec = rec[np.any(rec != j, axis=1)]
        offset = (at - (rec + 0.5)) / ratio  # source cells
        rho = np.sqrt((offset * offset).sum(axis=1))
        weight = band_weight(rho, kind) * fade_mask(rho, fade)
        keep = weight > 0.0
        if not keep.any():
            continue
        rec, offset, weight = rec[keep], offset[keep], weight[keep]
        w = offset * cell
        spread = np.maximum(values[_SECOND] / values[3] - centroid * centroid, 0.0) * cell * cell
        den = ((w * w).sum(axis=1)[:, None] + REG * face0 + VARIANCE_WEIGHT * spread.sum()) ** 1.5
        front, back = tensor_facing(np.broadcast_to(values[:TENSOR_CHANNELS], (len(w), TENSOR_CHANNELS)),
                                    face * w / den, w, den, face)
        tie = np.abs(offset) < TIE
        share = np.prod(np.where(tie[:, None, :], 0.5, ((w > 0)[:, None, :] == _OCTANT_BITS[None]).astype(float)),
                        axis=2)
        yield ((rec[:, 2] * ny + rec[:, 1]) * nx + rec[:, 0], np.minimum(front * weight, OCTANT_SR),
               np.minimum(back * weight, OCTANT_SR), w, share)


def visibility(nearer: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """The visibility (P,) of sources in directions ``toward`` (P, 3) past the nearer zones'
    sums ``nearer`` (P, 20) at their receivers: ``1 - fullness`` inside the nearer zones' cap,
    1 outside it (the module's docstring)."""
    front = np.minimum(nearer[:, 0:8], OCTANT_SR).sum(axis=1)
    d, weight = nearer[:, 16:19], nearer[:, 19]
    length = np.linalg.norm(d, axis=1)
    resultant = np.clip(length / np.maximum(weight, 1e-30), 0.0, 1.0)
    cap = FULL_CAP_WEIGHT * front + (1.0 - FULL_CAP_WEIGHT) * np.maximum(4.0 * np.pi * (1.0 - resultant), front)
    fullness = np.where(cap > 0.0, front / np.maximum(cap, 1e-30), 0.0)
    cos_edge = 1.0 - cap / (2.0 * np.pi)
    cos_toward = (toward * d).sum(axis=1) / np.maximum(np.linalg.norm(toward, axis=1) * length, 1e-30)
    return 1.0 - fullness * (cos_toward >= cos_edge)


def _add(sums: np.ndarray, flat: np.ndarray, front: np.ndarray, back: np.ndarray, w: np.ndarray,
         share: np.ndarray, vis: Optional[np.ndarray] = None) -> None:
    """Pairs into per-receiver sums (N, 20), weighed by ``vis``."""
    if vis is not None:
        front, back = front * vis, back * vis
    n = len(sums)
    for o in range(8):
        sums[:, o] += np.bincount(flat, front * share[:, o], n)
        sums[:, 8 + o] += np.bincount(flat, back * share[:, o], n)
    half = 0.5 * (front + back)
    unit = w / np.sqrt(np.maximum((w * w).sum(axis=1), 1e-30))[:, None]
    for axis in range(3):
        sums[:, 16 + axis] += np.bincount(flat, unit[:, axis] * half, n)
    sums[:, 19] += np.bincount(flat, half, n)


def _downsample(x: np.ndarray, shape: tuple) -> np.ndarray:
    """The mean (z, y, x, C) of each coarse cell's existing children, on grid ``shape``."""
    nz, ny, nx = x.shape[:3]
    pad = ((0, nz % 2), (0, ny % 2), (0, nx % 2), (0, 0))
    padded, count = np.pad(x, pad), np.pad(np.ones((nz, ny, nx, 1)), pad)
    out, n = np.zeros(tuple(shape) + x.shape[-1:]), np.zeros(tuple(shape) + (1,))
    for cz in (0, 1):
        for cy in (0, 1):
            for cx in (0, 1):
                out += padded[cz::2, cy::2, cx::2]
                n += count[cz::2, cy::2, cx::2]
    return out / np.maximum(n, 1.0)


def propagate_visibility(seeds: np.ndarray, cell_size: np.ndarray, receivers: str = "fine",
                         own: Optional[np.ndarray] = None) -> np.ndarray:
    """The result (nz, ny, nx, 20), as :func:`.propagate.propagate`'s, of tensor seeds
    (nz, ny, nx, 16), the zones composed near to far by visibility; ``receivers`` is one of
    :data:`RECEIVERS`. ``own`` (cells, 20), the sums of each cell's own surface
    (:func:`.own_cell.own_cell_sums`), joins the volume grid's sums first: nearer than every
    zone, it hides from the second zone on (the first, within NEAR, is never hidden)."""
    if receivers not in RECEIVERS:
        raise ValueError(f"receivers must be one of {', '.join(RECEIVERS)}, not {receivers!r}")
    cell0 = kernel_cells(cell_size)  # as the GPU
    shapes = level_shapes(seeds.shape[:3])
    levels = [second_moment_seeds(np.asarray(seeds, dtype=np.float64))]
    for _ in shapes[1:]:
        levels.append(pool_second_moments(levels[-1]))
    top = len(levels) - 1
    coarser = {"fine": None, "finer": 2, "levels": 1}[receivers]  # level l on grid l - coarser

    def grid_of(lvl: int) -> int:
        return 0 if coarser is None else max(lvl - coarser, 0)
    # Each receiver grid's sums of the zones done so far (the fine layout uses grid 0 alone).
    sums = [np.zeros((int(np.prod(s)), _SUM_CHANNELS)) for s in shapes]
    if own is not None:
        sums[0] += own

    def nearer_on(g: int) -> np.ndarray:
        """The zones done so far on grid g: the finer grids' sums averaged down, and g's own."""
        total = sums[0].reshape(shapes[0] + (_SUM_CHANNELS,))
        for k in range(1, g + 1):
            total = _downsample(total, shapes[k]) + sums[k].reshape(shapes[k] + (_SUM_CHANNELS,))
        return total.reshape(-1, _SUM_CHANNELS)

    for index, zone in enumerate(zones(top)):
        parts = []
        nearer_by_grid: dict[int, np.ndarray] = {}  # a zone's two parts may share a grid
        for lvl, fade in zone:
            g = grid_of(lvl)
            nearer = None  # the core has nothing nearer
            if index:
                nearer = nearer_by_grid.get(g)
                if nearer is None:
                    nearer = nearer_by_grid[g] = nearer_on(g)
            part = np.zeros_like(sums[g])
            for flat, front, back, w, share in source_pairs(levels[lvl], lvl, top, cell0, shapes[g], g, fade):
                _add(part, flat, front, back, w, share, None if nearer is None else visibility(nearer[flat], w))
            parts.append((g, part))
        for g, part in parts:  # a zone's parts add, after all of them saw the same nearer zones
            sums[g] += part
    total = sums[len(shapes) - 1].reshape(shapes[-1] + (_SUM_CHANNELS,))
    for g in range(len(shapes) - 2, -1, -1):
        total = sums[g].reshape(shapes[g] + (_SUM_CHANNELS,)) + upsample(total, shapes[g])
    out = np.zeros(tuple(shapes[0]) + (RESULT_CHANNELS,))
    out[..., :19] = total[..., :19]
    return out
