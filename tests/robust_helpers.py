"""Shared pieces of the robustness tests: hypothesis settings, generators, GPU stage runners.

Hypothesis runs derandomized (a fixed seed per test, no example database), so CI sees the
same cases every run; the ``stress`` twins of each property run many more.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from aogpu.grid import DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF, Grid, N_OCTANTS
from aogpu.gl.octants import octant_layout, upload_octants
from aogpu.sweep import read_swept, sweep

_COMMON = dict(derandomize=True, database=None, deadline=None, print_blob=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                      HealthCheck.function_scoped_fixture])


def ci(max_examples: int) -> settings:
    """Settings for a CI property: fixed cases. ``AOGPU_HYPOTHESIS_SCALE`` multiplies the count."""
    scale = float(os.environ.get("AOGPU_HYPOTHESIS_SCALE", "1"))
    return settings(max_examples=max(1, int(max_examples * scale)), **_COMMON)


def stress(max_examples: int) -> settings:
    """Settings for the long run of the same property (``pytest -m stress``)."""
    return settings(max_examples=max_examples, **_COMMON)


# -- meshes on an exact lattice ------------------------------------------------------------
#: Vertices lie on a lattice of 1/LATTICE cell in grid coordinates. Mesh coordinates are
#: ``lo + g * CELL`` with a power-of-two cell and a dyadic ``lo``, so the float64 -> float32
#: grid coordinates the GPU sees are exact, and mirrors and translations by whole cells are
#: exact too: those properties can then be held to bit-identity instead of a tolerance.
LATTICE = 8
CELL = 0.25
LO = np.array([-3.0, 1.5, -0.75])


def lattice_bounds(res: tuple[int, int, int], lo: np.ndarray = LO) -> np.ndarray:
    return np.stack([lo, lo + CELL * np.asarray(res, dtype=np.float64)])


@st.composite
def lattice_soups(draw, res: tuple[int, int, int], max_faces: int = 10, margin: int = 2):
    """Triangle soups (vertices (3F, 3) in mesh units, faces (F, 3)) with non-zero area.

    Corners range ``margin`` cells beyond the grid on every side, so clipping is exercised.
    """
    n = draw(st.integers(1, max_faces))
    tris = []
    for _ in range(n):
        p0 = np.array([draw(st.integers(-margin * LATTICE, (r + margin) * LATTICE)) for r in res])
        span = LATTICE * (max(res) + 2)
        e1 = np.array([draw(st.integers(-span, span)) for _ in range(3)])
        e2 = np.array([draw(st.integers(-span, span)) for _ in range(3)])
        # Keep every triangle non-degenerate without rejection sampling (which makes
        # hypothesis's smallest example huge): repair a zero edge or parallel edges.
        if not e1.any():
            e1 = np.array([1, 0, 0])
        if not np.cross(e1, e2).any():
            axis = int(np.argmin(np.abs(e1)))
            e2 = np.cross(e1, np.eye(3, dtype=np.int64)[axis])
        tris.append(np.stack([p0, p0 + e1, p0 + e2]).astype(np.float64) / LATTICE)
    grid_v = np.concatenate(tris)
    vertices = LO + grid_v * CELL
    faces = np.arange(len(vertices), dtype=np.int64).reshape(-1, 3)
    return vertices, faces


resolutions_small = st.tuples(st.integers(1, 12), st.integers(1, 12), st.integers(1, 12))


# -- random coverage grids -----------------------------------------------------------------
SEED_MAX = 1.0 / np.sqrt(3.0)  # the largest seed the voxeliser writes


@st.composite
def coverage_grids(draw, max_side: int = 20):
    """Seeds (8, nz, ny, nx) float32 in [0, 1]: sparse, dense, solid or empty, with edge values."""
    res = draw(st.tuples(st.integers(1, max_side), st.integers(1, max_side), st.integers(1, max_side)))
    nx, ny, nz = res
    kind = draw(st.sampled_from(["sparse", "dense", "solid", "empty", "ones", "tiny", "mixed"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    shape = (N_OCTANTS, nz, ny, nx)
    if kind == "empty":
        seeds = np.zeros(shape)
    elif kind == "solid":
        seeds = np.full(shape, SEED_MAX)
    elif kind == "ones":
        seeds = np.ones(shape)
    else:
        density = {"sparse": 0.03, "dense": 0.5, "tiny": 0.2, "mixed": 0.2}[kind]
        mask = rng.random(shape) < density
        values = rng.random(shape) * (SEED_MAX if kind != "mixed" else 1.0)
        if kind == "tiny":  # denormal-range and near-underflow seeds
            values = 10.0 ** rng.uniform(-44, -30, shape)
        if kind == "mixed":  # exact edge values 0, tiny, max seed and 1 mixed in
            edge = rng.choice([0.0, 1e-40, SEED_MAX, 1.0], size=shape)
            values = np.where(rng.random(shape) < 0.3, edge, values)
        seeds = np.where(mask, values, 0.0)
    return seeds.astype(np.float32)


def unit_grid(res: tuple[int, int, int]) -> Grid:
    return Grid.make([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], res)


def gpu_sweep(ctx, seeds: np.ndarray, combine: str = DEFAULT_COMBINE,
              exclude_self: bool = DEFAULT_EXCLUDE_SELF, method: str | None = None,
              occupied: np.ndarray | None = None) -> np.ndarray:
    """Run the GPU sweep stage on seeds (8, nz, ny, nx) float32; returns (8, nz, ny, nx) float32.

    ``method`` picks the layout (default: the device's), ``occupied`` the start box."""
    nz, ny, nx = seeds.shape[1:]
    grid = unit_grid((nx, ny, nz))
    ctx.make_current()
    buf = ctx.gl.buffer(octant_layout(grid.resolution).texels(np.asarray(seeds, dtype=np.float32)).tobytes())
    swept = None
    try:
        swept = sweep(ctx, grid, buf, combine, occupied=occupied, method=method, exclude_self=exclude_self)
        return read_swept(grid, swept)
    finally:
        buf.release()
        if swept is not None:
            swept.release()


def gpu_encode(ctx, swept: np.ndarray) -> np.ndarray:
    """Run the GPU encode stage on swept values (8, nz, ny, nx); returns (nz, ny, nx, 4) float32."""
    from aogpu.encode import encode, read_volume

    nz, ny, nx = swept.shape[1:]
    grid = unit_grid((nx, ny, nz))
    ctx.make_current()
    buf = upload_octants(ctx, grid.resolution, swept)
    tex = None
    try:
        tex = encode(ctx, grid, buf)
        return read_volume(grid, tex)
    finally:
        buf.release()
        if tex is not None:
            tex.release()


def sweep_tolerance(res: tuple[int, int, int]) -> float:
    """Absolute GPU-vs-float64 tolerance of a swept value.

    Each step rounds a few times (about 4 float32 ulps of a value <= 1, i.e. 2^-22), and the
    recurrence passes upstream error on with total weight <= 1 (dv/da + dv/db + dv/dc <= 1 for
    the three combine functions), so the error is at most that per step times the longest
    dependency chain, nx + ny + nz.
    """
    return 2.0**-22 * (sum(res) + 1)


def assert_volume_valid(data: np.ndarray, octants: np.ndarray | None = None) -> None:
    """Every output finite and in range: W and octants in [0, 1], |xyz| <= W (float32 rounding)."""
    assert np.all(np.isfinite(data)), "non-finite volume values"
    w = data[..., 3]
    assert w.min() >= 0.0 and w.max() <= 1.0, (w.min(), w.max())
    length = np.linalg.norm(data[..., :3].astype(np.float64), axis=-1)
    # |xyz| = W * |D| / max(|D|, eps) <= W up to a few float32 roundings of the product.
    assert np.all(length <= w * (1 + 2.0**-20) + 1e-30), float((length - w).max())
    if octants is not None:
        assert np.all(np.isfinite(octants))
        assert octants.min() >= 0.0 and octants.max() <= 1.0, (octants.min(), octants.max())


def rss_bytes() -> int:
    """Resident set size of this process from /proc (Linux)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def pair_direction(swept: np.ndarray) -> np.ndarray:
    """D (nz, ny, nx, 3) in float64 from swept (8, nz, ny, nx): the encode stage's D."""
    v = np.asarray(swept, dtype=np.float64)
    d = np.empty(v.shape[1:] + (3,))
    for axis in range(3):
        bit = 1 << axis
        d[..., axis] = sum(v[o] - v[o | bit] for o in range(N_OCTANTS) if not o & bit)
    return d


def encode_tolerance(swept: np.ndarray) -> np.ndarray:
    """Per-cell absolute tolerance (nz, ny, nx, 4) of the GPU encode of ``swept`` vs float64.

    W sums 8 float32 values: a few ulps of 1. xyz = D W / max(|D|, eps): its relative error is
    D's error over max(|D|, eps) plus a few ulps. D's float32 error is a few ulps of the pair
    differences it sums (they are exact where opposite octants are close), so near-isotropic
    cells, where |D| is small, stay precise instead of being amplified up to 1/eps = 1e4.
    """
    from aogpu.grid import DIRECTION_EPSILON

    v = np.asarray(swept, dtype=np.float64)
    w = v.mean(axis=0)
    scale = np.zeros(w.shape)
    for axis in range(3):
        bit = 1 << axis
        scale = np.maximum(scale, sum(np.abs(v[o] - v[o | bit]) for o in range(N_OCTANTS) if not o & bit))
    length = np.linalg.norm(pair_direction(v), axis=-1)
    xyz_tol = w * (2.0**-21 * scale / np.maximum(length, DIRECTION_EPSILON) + 2.0**-20) + 1e-9
    return np.concatenate([np.repeat(xyz_tol[..., None], 3, axis=-1), np.full(w.shape + (1,), 2.0**-20)], axis=-1)


def assert_encoded(data: np.ndarray, swept: np.ndarray, factor: float = 1.0) -> None:
    """The GPU ``data`` is the encode of ``swept`` within :func:`encode_tolerance` (times ``factor``)."""
    from aogpu.reference import encode

    err = np.abs(data.astype(np.float64) - encode(np.asarray(swept, dtype=np.float64)))
    tol = factor * encode_tolerance(swept)
    assert np.all(err <= tol), f"encode error {float((err - tol).max()):.3g} above tolerance"


def reference_bracket(mesh, grid, two_sided: bool = False, combine: str = DEFAULT_COMBINE,
                      margin: float = 1e-5, exclude_self: bool = DEFAULT_EXCLUDE_SELF) -> tuple[np.ndarray, np.ndarray]:
    """Float64 swept values (8, nz, ny, nx) for cells shrunk and grown by ``margin`` cells.

    The GPU's float32 coverage test can go either way for a triangle that grazes a cell; the
    sweep is monotone in the seeds, so the GPU must lie between these two (within the sweep
    tolerance). A few grazing cells can move many swept values downstream, which is why a
    plain element-wise tolerance against the reference does not work for real meshes.
    """
    from aogpu.reference import sweep as ref_sweep
    from aogpu.reference import voxelize as ref_voxelize
    from aogpu.voxelize import face_normals, grid_vertices

    gv = grid_vertices(grid, mesh)
    normals = face_normals(mesh)
    lo, _ = ref_voxelize(grid, gv, mesh.faces, normals, two_sided, half=0.5 - margin)
    hi, _ = ref_voxelize(grid, gv, mesh.faces, normals, two_sided, half=0.5 + margin)
    return ref_sweep(lo, combine, exclude_self), ref_sweep(hi, combine, exclude_self)


def assert_in_bracket(volume, mesh, two_sided: bool = False, combine: str = DEFAULT_COMBINE,
                      exclude_self: bool = DEFAULT_EXCLUDE_SELF) -> None:
    """GPU octants within the reference bracket, and the data their encode."""
    lo, hi = reference_bracket(mesh, volume.grid, two_sided, combine, exclude_self=exclude_self)
    # The GPU seed is computed from a float32 normal in float32: up to ~2e-7 from float64.
    tol = sweep_tolerance(volume.resolution) + 1e-6
    assert np.all(volume.octants >= lo - tol), float((lo - volume.octants).max())
    assert np.all(volume.octants <= hi + tol), float((volume.octants - hi).max())
    assert_encoded(volume.data, volume.octants)
