"""The solid-angle propagation's constants and tap tables, shared by the GPU stage
(:mod:`aogpu.propagate`) and its numpy mirror (:mod:`aogpu.reference.propagate`).

What it computes: at every cell centre, the solid angle of the mesh surface that faces it,
``Omega = sum over surface of max(0, -n.u) dA / r^2``, with no shadowing between occluders (for
one closed convex occluder seen from outside this is its exact solid angle: each ray enters it
through one front face), and ``D``, the solid-angle-weighted direction toward it. The volume
stores ``(D_hat * W, W)`` with ``W = Omega / 4pi``, the cap the shader evaluates.

Per cell the surface is summarised by its clipped parts (grid units): the net area vector
``sum a``, the area, the *area tensor* ``S = sum |a|``, ``T = sum a a^T / |a|`` (the absolute
area the cell projects toward ``u`` is at most ``sqrt(S u^T T u)``, exactly for one plane or the
two sides of a sheet) and the area-weighted centroid.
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
#: Channels per cell: (a xyz, A), (T_xx, T_yy, T_zz, S), (T_xy, T_xz, T_yz, 0), (A * centroid
#: xyz, 0): a the net clipped area vector and A the clipped area, in units of the cell's face,
#: S and T the area tensor (the module's docstring), centroid from the cell's low corner in
#: cells (:func:`aogpu.reference.propagate_tensor.tensor_seeds`).
VEC4_PER_CELL = 4
#: Words per cell of the seeds' fixed-point sums (``solid_angle_seeds.comp``): the channels.
SEED_WORDS = 4 * VEC4_PER_CELL
#: Changes with every change of what a solid-angle bake returns for the same input, so a
#: :class:`~aogpu.cache.BakeCache` never serves a volume of an older method (1: the per-axis
#: summary, before stop 25; 2: faces on cell planes seeded once, the area tensor; 3: the
#: kernels in :func:`kernel_cells`' unit, which changes meshes far from unit size only).
REVISION = 3
#: Fixed-point scale of the GPU's atomic sums of clipped area (uint atomics are exact and
#: portable; float atomics are an NV extension).
FIXED_SCALE = float(1 << 20)
#: Fixed-point scale of the level sums' F and B (integer atomics: the sums are the same in any
#: order, so the bake is deterministic; D has 64-bit sums, see solid_angle_part.glsl). Each
#: source adds at most OCTANT_SR to a receiver's F or B, and a receiver has at most MAX_TAPS
#: sources per level, so a sum stays below MAX_TAPS * OCTANT_SR = 393, under 2^32 / ACC_SCALE.
ACC_SCALE = float(1 << 22)
#: The solid angle of one octant of directions: no single source cell can cover more of it,
#: so each source's front and back parts are clamped to it before they are summed.
OCTANT_SR = float(np.pi / 2)
#: The most sources one receiver sums per level (the longest tap list; the top level has 8).
MAX_TAPS = 250
#: Bytes of one receiver's sums of one level (``SolidAnglePart`` in ``solid_angle_part.glsl``):
#: F and B per octant, and the direction's low and high words.
PART_BYTES = 4 * (8 + 8 + 4 + 4)
#: GPU bytes per cell at the stage's peak, the last composition: the seeds' fixed-point sums
#: (SEED_WORDS x u32), levels 1 and 0's sums (both on the volume's grid), the volume texture,
#: level 0's source list, and the rest of the pyramid, its source lists, the coarser levels'
#: sums and their composed results (VEC4_PER_CELL vec4, 1 u32, a level's sums and 5 vec4 per
#: coarse cell, at most 1/7 of the volume's cells in all; the stage keeps every level's until
#: the bake ends). ``composition="visibility-finer"`` needs less: the volume's grid holds one
#: receiver's sums (PART_BYTES) and a cap vec4 per cell, the grids above it their sums, a cap,
#: three total vec4 and the 5 vec4 of their result per (coarser) cell.
DEVICE_BYTES_PER_CELL = (4 * SEED_WORDS + 2 * PART_BYTES + 16 + 4
                         + (16 * VEC4_PER_CELL + 4 + PART_BYTES + 16 * 5) // 7)
#: Receiver offsets one scatter invocation of the top level runs over (the dispatch's z axis
#: splits the list). Below the top, a source runs over the ball of receivers within FAR of its
#: centroid, its radius widened by SPAN_MARGIN receiver cells so float rounding drops none
#: (those beyond FAR have weight 0: the result is the taps' sum).
SCATTER_CHUNK = 64
SPAN_MARGIN = 0.01
#: Edge, in cells of the volume's grid, of the blocks in which the scatters of levels 0 and 1
#: record where their sources can reach (``SA_REACH_BLOCK`` in the shaders), so the last
#: composition reads no sums in blocks none can.
REACH_BLOCK = 4


def kernel_cells(cell_size) -> np.ndarray:
    """The cell's edges (3,) in the kernel's unit of length: ``cell_size`` over the power of
    two nearest its longest edge. A solid angle has no unit, so every kernel works in this one:
    the scaling is exact (a power of two), so a mesh of usual size gets the same float32 sums
    bit for bit, and one of any size keeps them in range. In mesh units, a 1e-6 mesh's
    squared projected areas (~1e-42) flushed to 0 and a 1e20 mesh's overflowed."""
    c = np.asarray(cell_size, dtype=np.float64)
    return c / 2.0 ** np.round(np.log2(c.max()))


def cell_faces(cell_size) -> np.ndarray:
    """The areas (3,) of a cell's faces across x, y and z: ``(cy cz, cx cz, cx cy)`` for a cell
    of size ``cell_size`` (3,), in its units squared."""
    c = np.asarray(cell_size, dtype=np.float64)
    return np.array([c[1] * c[2], c[0] * c[2], c[0] * c[1]])


def level_shapes(shape: tuple[int, int, int]) -> list[tuple[int, int, int]]:
    """Array shapes (nz, ny, nx) of the pyramid's levels, level 0 first."""
    shapes = [tuple(int(s) for s in shape)]
    while max(shapes[-1]) > TOP_SIZE:
        shapes.append(tuple((s + 1) // 2 for s in shapes[-1]))
    return shapes


#: The two fades of a level's band (:func:`band_weight`): below NEAR its weight rises from the
#: level below (``1 - phi(2 rho)``, nonzero from FAR/4), from NEAR on it falls to the level above
#: (``phi(rho)``). With FAR = 2 NEAR they meet at NEAR, and the outer fade of one level and the
#: inner fade of the next weigh the same surfaces with weights that sum to one: a distance
#: *zone*, which the prototype composition ``"zones"`` (:func:`aogpu.reference.propagate.propagate`)
#: sums before it composes.
FADES = ("inner", "outer")


def fade_mask(rho: np.ndarray, fade: str) -> np.ndarray:
    """1.0 where a source ``rho`` cells (of its level) away lies in the band's ``fade``
    (:data:`FADES`, or ``"whole"``: everywhere), else 0.0."""
    rho = np.asarray(rho, dtype=np.float64)
    if fade == "whole":
        return np.ones_like(rho)
    if fade not in FADES:
        raise ValueError(f"fade must be 'whole' or one of {', '.join(FADES)}, not {fade!r}")
    return (rho < NEAR if fade == "inner" else rho >= NEAR).astype(np.float64)


#: How a solid-angle bake composes its levels (``BakeOptions.composition``): ``"bands"``, each
#: level's band over the coarser ones as independent occluders (the default); or
#: ``"visibility-finer"``, the distance zones summed from near to far, each source hidden where
#: the nearer zones' cap covers its direction, level l >= 2 evaluated one grid finer than the
#: bands' (:func:`receiver_grid`); or ``"visibility-finer-own"``, the same with each cell's own
#: surface, exactly, as the nearest zone (:data:`OWN_CELL_COMPOSITIONS`). The names are the
#: reference's (``aogpu.reference.bake(..., composition=...)``), whose further prototypes the
#: GPU does not bake.
COMPOSITIONS = ("bands", "visibility-finer", "visibility-finer-own")
#: The compositions whose seeds pass also sums each cell's own surface at its centre, exactly
#: (``solid_angle_own.glsl``; the reference's :mod:`aogpu.reference.own_cell`): the volume
#: grid's nearest zone, ahead of level 0's (which leaves a source's own cell out).
OWN_CELL_COMPOSITIONS = ("visibility-finer-own",)
#: ``"visibility-finer"``: the weight of a pooled source's positional variance in the kernel's
#: regulariser (the kernels' unit squared): 1 is the second-order value for a patch straight ahead;
#: 0.5 is what the plate test wants of the single values tried (0, 0.5, 1; BENCHMARKS.md,
#: "Stop 26"), so it is a chosen constant, not derived.
VARIANCE_WEIGHT = 0.5
#: ``"visibility-finer"``: the nearer zones' cap (its solid angle) between two estimates, their
#: front-facing solid angle as one full cap (weight 1) and the uniform cap with their mean
#: resultant (weight 0). The full cap alone gets the plate right on every grid tried and costs
#: surface receivers; the uniform cap alone the reverse (BENCHMARKS.md): a chosen constant.
FULL_CAP_WEIGHT = 0.5
#: ``"visibility-finer"``: the fixed-point scale of its receivers' sums, which on the volume's
#: grid hold levels 0, 1 and 2 (:func:`receiver_grid`) and, with the own cell, its own surface
#: (saturating at OCTANT_SR): (3 * MAX_TAPS + 1) * OCTANT_SR = 1180 stays under
#: 2^32 / VISIBILITY_ACC_SCALE (the bands keep a level a sum, ACC_SCALE).
VISIBILITY_ACC_SCALE = float(1 << 21)


def receiver_grid(lvl: int) -> int:
    """``"visibility-finer"``: the pyramid level whose cells receive level ``lvl``'s sources:
    the volume's grid for levels 0 to 2, level ``lvl - 2`` above (the bands use ``lvl - 1``)."""
    return max(lvl - 2, 0)


def zones(top: int) -> list[list[tuple[int, str]]]:
    """The distance zones nearest first, each a list of (level, fade) of a pyramid whose top
    level is ``top`` (:func:`fade_mask`; a one-level pyramid is one zone): the core inside
    level 0's NEAR, the outer fade of each level with the inner fade of the next, the top's
    outer fade."""
    if top == 0:
        return [[(0, "whole")]]
    return [[(0, "inner")]] + [[(lvl, "outer"), (lvl + 1, "inner")] for lvl in range(top)] + [[(top, "outer")]]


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
    parity index ``px + 2 py + 4 pz``. For ``ratio`` 1 only run 0 applies (every receiver is its
    own parent, parity 0)."""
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


def top_offsets(src_shape: tuple[int, int, int], ratio: int) -> np.ndarray:
    """The receivers a source ``j`` of the top level reaches (all of them): every offset
    (O, 3) int32 (x, y, z) from ``ratio * j`` to a receiver of a grid ``ratio`` times finer
    than the level of shape ``src_shape`` (nz, ny, nx), for every ``j`` (the GPU skips
    receivers off the grid). Below the top the GPU scatters over the ball of receivers within
    FAR of each source's centroid instead, a subset of its :func:`taps` pairs."""
    span = max(src_shape)
    r = np.arange(-ratio * (span - 1), ratio * span)
    t = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)[:, ::-1]
    return np.ascontiguousarray(t.astype(np.int32))
