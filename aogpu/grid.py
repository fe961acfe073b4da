"""Bounds, grid shape and the conventions every stage shares.

Conventions, named once here and imported everywhere else (the GLSL side mirrors them
in ``shaders/lib/conventions.glsl`` and a test checks the two agree):

* **Axis order.** Every per-cell array is indexed ``[z, y, x]``, i.e. shape
  ``(nz, ny, nx)`` (with trailing channels where there are any). ``resolution`` is given
  and stored in ``(nx, ny, nz)`` order, like coordinates.
* **Cells.** Cell ``(i, j, k)`` (x, y, z indices) spans ``lo + [i, i+1] * cell_size`` on x
  and likewise on y and z; its centre is at ``lo + (index + 0.5) * cell_size``. *Grid
  coordinates* measure position in cells from ``lo``, so cell ``i`` spans ``[i, i+1]``.
* **Octants.** Octant ``o`` in 0..7 has sign vector ``s_o`` with bit 0 of ``o`` the x sign,
  bit 1 the y sign and bit 2 the z sign; a set bit is +1, a clear bit -1 (as in Willmott's
  reference code). Octant arrays are indexed ``[o, z, y, x]``.
* **Sweep direction.** Octant ``o``'s sweep travels along ``+s_o``: it carries occlusion from
  occluders on the ``-s_o`` side of a cell to receivers on the ``+s_o`` side.
* **Direction vectors.** A stored direction points *from the receiver toward the occluders*.
* **Returned quantity.** Occlusion, not visibility: 0 means open sky, 1 fully blocked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from .errors import GridError

#: ``OCTANT_SIGNS[o]`` is the sign vector ``s_o`` (x, y, z) of octant ``o``; shape (8, 3).
OCTANT_SIGNS: np.ndarray = np.array(
    [[1.0 if (o >> axis) & 1 else -1.0 for axis in range(3)] for o in range(8)]
)
OCTANT_SIGNS.setflags(write=False)

#: Number of octants, i.e. of sweeps.
N_OCTANTS = 8

#: Below this length (in swept-value units) the summed octant direction ``D`` is scaled
#: down linearly instead of normalised: the stored xyz is continuous in ``D`` and never NaN.
#: Mirrors ``AO_DIRECTION_EPSILON`` in ``shaders/lib/conventions.glsl``.
DIRECTION_EPSILON = 1e-4

#: The sweep's combine functions, by name; the index is the GLSL ``AO_COMBINE`` value in
#: ``shaders/bake/combine.glsl``.
COMBINE_MODES = ("willmott", "average", "max", "blend", "scaled")

#: ``scaled`` is Willmott's combine at this many cells per axis; see :func:`combine_lambda`.
SCALED_REFERENCE_CELLS = 16

#: The default sweep: the ``scaled`` combine with each cell's own seed left out. Chosen by
#: ``aogpu bench accuracy`` (BENCHMARKS.md): lower mean RMSE than Willmott's published
#: recurrence at 16, 32 and 64 cells, and, unlike it, no worse at 64 than at 32 on average.
DEFAULT_COMBINE = "scaled"
DEFAULT_EXCLUDE_SELF = True

#: The voxeliser's two layouts (identical results; see :mod:`aogpu.voxelize`).
VOXELIZE_METHODS = ("raster", "columns")
#: The sweep's two layouts (identical results; see :mod:`aogpu.sweep`).
SWEEP_METHODS = ("rows", "planes")


def combine_lambda(resolution: "Resolution") -> float:
    """Weight of the product term of the ``scaled`` combine, ``(a + b + c - lambda*abc) / 3``.

    Behind an occluder the recurrence ``v' = v - lambda * v^3 / 3`` decays like
    ``v ~ sqrt(3 / (2 * lambda * n))`` after ``n`` cells; with ``lambda`` proportional to the
    cell size the decay is the same per distance across the box at every resolution. It is
    Willmott's ``lambda = 1`` at 16 cells per axis (``SCALED_REFERENCE_CELLS``), ``16 / N``
    above (``N`` the geometric mean of the cell counts), and never above 1.
    """
    nx, ny, nz = parse_resolution(resolution)
    n = (nx * ny * nz) ** (1.0 / 3.0)
    return min(1.0, SCALED_REFERENCE_CELLS / n)

#: Default growth parameter of the bounds (Malmer et al. 2005; Willmott's tool uses 0.5).
DEFAULT_EPS = 0.5

#: Largest number of cells on one axis that aogpu accepts (GL guarantees 3D textures of
#: at least 256; devices report more, and ``Context`` checks the real limit).
MAX_RESOLUTION = 2048

@dataclass(frozen=True)
class Longest:
    """Ask for a grid of cubic cells with ``cells`` along the box's longest axis."""

    cells: int


@dataclass(frozen=True)
class CellSize:
    """Ask for a grid of cubic cells of edge ``size`` (mesh units)."""

    size: float


Resolution = Union[int, Sequence[int], Longest, CellSize]


def parse_resolution(resolution: Resolution) -> tuple[int, int, int]:
    """Turn an int (a cube) or an ``(nx, ny, nz)`` triple into a validated triple.

    Raises :class:`GridError` for anything that is not a positive integer per axis; nothing
    is rounded or clamped.
    """
    if isinstance(resolution, (bool, np.bool_)):
        raise GridError(f"resolution must be an int or (nx, ny, nz), not {resolution!r}")
    if isinstance(resolution, (str, bytes)):  # iterable, but "32" is not (3, 2)
        raise GridError(f"resolution must be an int or (nx, ny, nz) of ints, not the string {resolution!r}")
    if isinstance(resolution, (int, np.integer, float, np.floating)):
        values = [resolution] * 3
    else:
        try:
            values = list(resolution)
        except TypeError:
            raise GridError(
                f"resolution must be an int or (nx, ny, nz), not {resolution!r}"
            ) from None
        if len(values) != 3:
            raise GridError(
                f"resolution needs 3 values (nx, ny, nz), got {len(values)}: {resolution!r}"
            )
    out = []
    for axis, v in zip("xyz", values):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            if isinstance(v, (float, np.floating)) and float(v).is_integer():
                v = int(v)
            else:
                raise GridError(
                    f"resolution on {axis} must be a whole number of cells, got {v!r}"
                )
        if v < 1:
            raise GridError(f"resolution on {axis} must be at least 1, got {v}")
        if v > MAX_RESOLUTION:
            raise GridError(
                f"resolution on {axis} is {v}, above the largest supported ({MAX_RESOLUTION})"
            )
        out.append(int(v))
    return (out[0], out[1], out[2])


def grown_bounds(mesh_lo: np.ndarray, mesh_hi: np.ndarray, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Grow a mesh's box so the volume covers the region where it casts occlusion.

    Each side of axis x moves out by ``a_x = sqrt(d_y * d_z / (4 pi eps))`` (likewise y, z;
    Malmer et al. 2005), where ``d`` is the box size. Returns ``(2, 3)`` float64 ``[lo, hi]``.
    """
    if not isinstance(eps, (int, float, np.floating, np.integer)) or not math.isfinite(eps):
        raise GridError(f"eps must be a finite number, got {eps!r}")
    if eps <= 0:
        raise GridError(f"eps must be > 0 (it sets how far the bounds grow), got {eps}")
    lo = np.asarray(mesh_lo, dtype=np.float64)
    hi = np.asarray(mesh_hi, dtype=np.float64)
    d = hi - lo
    # sqrt(a) * sqrt(b), not sqrt(a * b): the product underflows for meshes below ~1e-160.
    r = np.sqrt(d)
    grow = np.array([r[1] * r[2], r[0] * r[2], r[0] * r[1]]) / math.sqrt(4.0 * math.pi * eps)
    return np.stack([lo - grow, hi + grow])


def check_bounds(bounds: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """Validate explicit bounds ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``; returns (2, 3) float64."""
    try:
        b = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        raise GridError(f"bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]], got {bounds!r}") from None
    if b.shape != (2, 3):
        raise GridError(f"bounds must have shape (2, 3) as [lo, hi], got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        raise GridError("bounds contain NaN or Inf; give finite [lo, hi] corners")
    for axis in range(3):
        if not b[1, axis] > b[0, axis]:
            what = "empty" if b[1, axis] == b[0, axis] else "inverted"
            raise GridError(
                f"bounds are {what} on {'xyz'[axis]}: lo={float(b[0, axis])!r}, hi={float(b[1, axis])!r}; "
                "hi must be greater than lo on every axis"
            )
    return b


@dataclass(frozen=True)
class Grid:
    """A box split into ``nx * ny * nz`` cells. ``bounds`` is (2, 3) float64 ``[lo, hi]``."""

    bounds: np.ndarray
    resolution: tuple[int, int, int]  # (nx, ny, nz)

    @classmethod
    def make(cls, bounds: np.ndarray | Sequence[Sequence[float]], resolution: Resolution) -> "Grid":
        return cls(check_bounds(bounds), parse_resolution(resolution))

    @property
    def lo(self) -> np.ndarray:
        return self.bounds[0]

    @property
    def hi(self) -> np.ndarray:
        return self.bounds[1]

    @property
    def shape(self) -> tuple[int, int, int]:
        """Array shape ``(nz, ny, nx)``."""
        nx, ny, nz = self.resolution
        return (nz, ny, nx)

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.resolution
        return nx * ny * nz

    @property
    def cell_size(self) -> np.ndarray:
        """Size of one cell per axis (x, y, z), in mesh units."""
        return (self.hi - self.lo) / np.asarray(self.resolution, dtype=np.float64)

    def to_grid(self, points: np.ndarray) -> np.ndarray:
        """Mesh coordinates (N, 3) to grid coordinates (N, 3), in float64."""
        return (np.asarray(points, dtype=np.float64) - self.lo) / self.cell_size

    def cell_centers(self) -> np.ndarray:
        """Centres of all cells in mesh coordinates, shape (nz, ny, nx, 3) ordered (x, y, z)."""
        nx, ny, nz = self.resolution
        z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
        idx = np.stack([x, y, z], axis=-1).astype(np.float64)
        return self.lo + (idx + 0.5) * self.cell_size


def fitted_grid(box: np.ndarray, spec: Union[Longest, CellSize]) -> "Grid":
    """A grid of cubic cells shaped like ``box`` (2, 3): a flat or long object gets a flat or
    long grid. The box grows symmetrically on each axis to a whole number of cells."""
    box = check_bounds(box)
    extent = box[1] - box[0]
    if isinstance(spec, Longest):
        longest = parse_resolution(spec.cells)[0]
        size = float(extent.max()) / longest
    else:
        size = spec.size
        if not isinstance(size, (int, float, np.floating, np.integer)) or not math.isfinite(size) or size <= 0:
            raise GridError(f"cell size must be a finite number > 0, got {size!r}")
        size = float(size)
    counts = np.maximum(np.ceil(extent / size - 1e-9), 1).astype(np.int64)
    res = parse_resolution(tuple(int(c) for c in counts))  # raises above MAX_RESOLUTION
    center = (box[0] + box[1]) / 2
    half = counts * size / 2
    return Grid(np.stack([center - half, center + half]), res)
