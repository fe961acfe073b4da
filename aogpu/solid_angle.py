"""The solid-angle propagation's constants and tap tables, shared by the GPU stage
(:mod:`aogpu.propagate`) and its numpy mirror (:mod:`aogpu.reference.propagate`).

What it computes: at every cell centre, the solid angle of the mesh surface that faces it,
``Omega = sum over surface of max(0, -n.u) dA / r^2``, with no shadowing between occluders (for
one closed convex occluder seen from outside this is its exact solid angle: each ray enters it
through one front face), and ``D``, the solid-angle-weighted direction toward it. The volume
stores ``(D_hat * W, W)`` with ``W = Omega / 4pi``, the cap the shader evaluates.

Per cell the surface is summarised by its clipped area (grid units): the positive and negative
parts of the area vector ``sum A n`` on each axis, the area, and the area-weighted centroid.
The sum over all cells is evaluated on a pyramid (cells 2^l as large, sums pooled): level 0
takes sources within ``FAR`` cells, each coarser level the sources ``NEAR/2 .. FAR`` of its own
cells away, blended by a smooth partition of distance so the bands sum to one. Level l >= 1 is
evaluated at the cell centres of level l - 1 and added there, upsampled trilinearly.
"""

from __future__ import annotations

import numpy as np

#: The bands' blend, in cells of the level: full weight inside NEAR, none beyond FAR.
NEAR = 1.5
FAR = 3.0
#: Kernel regularisation: ``1 / r^3`` becomes ``1 / (r^2 + REG * a)^1.5`` with ``a`` the fine
#: cell's face area, so a face one cell away subtends about what a square face does (0.806 sr
#: for a unit square at unit distance, against 1.0 for the point kernel).
REG = 0.155
#: Offsets (in source cells) this close to an octant's boundary plane count half to each side.
TIE = 1e-3
#: Pooling stops once every axis of a level has at most this many cells.
TOP_SIZE = 2
#: Channels per cell: (P+ xyz, A), (P- xyz, 0), (A * centroid xyz, 0); P the positive and
#: negative parts of the clipped area vector, in units of the cell's face, A the clipped
#: area, centroid from the cell's low corner in cells.
VEC4_PER_CELL = 3
#: Fixed-point scale of the GPU's atomic sums of clipped area (uint atomics are exact and
#: portable; float atomics are an NV extension).
FIXED_SCALE = float(1 << 20)


def level_shapes(shape: tuple[int, int, int]) -> list[tuple[int, int, int]]:
    """Array shapes (nz, ny, nx) of the pyramid's levels, level 0 first."""
    shapes = [tuple(int(s) for s in shape)]
    while max(shapes[-1]) > TOP_SIZE:
        shapes.append(tuple((s + 1) // 2 for s in shapes[-1]))
    return shapes


def band_weight(rho: np.ndarray, kind: str) -> np.ndarray:
    """Weight of a source ``rho`` cells (of the source's level) away: ``kind`` is ``"first"``
    (level 0), ``"middle"`` or ``"top"``. ``phi`` falls smoothly from 1 at NEAR to 0 at FAR;
    level 0 takes ``phi(rho)``, a middle level ``phi(rho) - phi(2 rho)``, the top ``1 - phi(2 rho)``."""
    def phi(t):
        x = np.clip((FAR - t) / (FAR - NEAR), 0.0, 1.0)
        return x * x * (3.0 - 2.0 * x)
    rho = np.asarray(rho, dtype=np.float64)
    if kind == "first":
        return phi(rho)
    if kind == "middle":
        return phi(rho) - phi(2.0 * rho)
    return 1.0 - phi(2.0 * rho)


def taps(ratio: int, parity: tuple[int, int, int] = (0, 0, 0), reach: float = FAR) -> np.ndarray:
    """Source offsets (T, 3) int32, (x, y, z), from a receiver's parent cell that can lie within
    ``reach`` source cells of the receiver: ``ratio`` 1 (same level, the cell itself left out)
    or 2 (receivers one level finer; ``parity`` is the receiver index mod 2)."""
    q = (np.asarray(parity, dtype=np.float64) + 0.5) / ratio  # receiver centre in its parent
    r = int(np.ceil(reach)) + 1
    t = np.stack(np.meshgrid(*[np.arange(-r, r + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)[:, ::-1]
    gap = np.maximum(0.0, np.maximum(t - q, q - (t + 1.0)))  # receiver to the source cell's box
    keep = np.sqrt((gap * gap).sum(axis=1)) < reach
    if ratio == 1:
        keep &= np.any(t != 0, axis=1)
    return np.ascontiguousarray(t[keep].astype(np.int32))


def tap_table(ratio: int, reach: float = FAR) -> tuple[np.ndarray, np.ndarray]:
    """All parities' taps concatenated (T, 3) and the start of each parity's run (9,);
    parity index ``px + 2 py + 4 pz``. For ``ratio`` 1 the eight runs are the same list."""
    runs = [taps(ratio, (p & 1, (p >> 1) & 1, (p >> 2) & 1), reach) for p in range(8)]
    start = np.zeros(9, dtype=np.int32)
    start[1:] = np.cumsum([len(r) for r in runs])
    return np.concatenate(runs), start


def top_taps(src_shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`tap_table` for the top level, which takes every source: all offsets that
    can reach a cell of a level of shape ``src_shape`` (nz, ny, nx), for all eight parities."""
    span = max(src_shape)
    r = np.arange(-span, span + 1)
    t = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)[:, ::-1].astype(np.int32)
    start = np.arange(9, dtype=np.int32) * len(t)
    return np.concatenate([t] * 8), start


def block_table(ratio: int, reach: float = FAR) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tap_table`'s taps grouped by the cell of the next level up that holds their
    source, so the shader skips a whole group when that cell is empty (empty sources add
    nothing: the result is the same). The group of tap ``t`` is ``floor((q + t) / 2)`` from the
    receiver's grandparent, with ``q`` the parent's index mod 2, so there is one table per
    (receiver parity ``p``, parent parity ``q``), combination ``p + 8 q``.

    Returns taps (T, 3) int32, blocks (B, 4) int32 ``(offset xyz, first tap)`` with one
    sentinel block closing each combination, and the first block of each combination (65,).
    """
    taps_out, blocks, block_start = [], [], [0]
    n_taps = 0
    for combo in range(64):
        p, q = combo & 7, combo >> 3
        t = taps(ratio, (p & 1, (p >> 1) & 1, (p >> 2) & 1), reach)
        qv = np.array([q & 1, (q >> 1) & 1, (q >> 2) & 1])
        group = np.floor_divide(qv + t, 2)
        keys, inverse = np.unique(group, axis=0, return_inverse=True)
        order = np.argsort(inverse.ravel(), kind="stable")
        t, inverse = t[order], inverse.ravel()[order]
        for k, key in enumerate(keys):
            members = t[inverse == k]
            blocks.append((*key, n_taps))
            taps_out.append(members)
            n_taps += len(members)
        blocks.append((0, 0, 0, n_taps))  # sentinel: where the last block's taps end
        block_start.append(len(blocks))
    return (np.concatenate(taps_out).astype(np.int32), np.array(blocks, dtype=np.int32),
            np.array(block_start, dtype=np.int32))
