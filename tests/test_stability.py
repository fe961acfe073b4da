"""Numerical stability: invariants on random meshes and random coverage grids, and extremes.

Properties run twice: a derandomized CI run (fixed cases) and a long ``stress`` twin.
Tolerances and the reason for each are stated where they are used.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import aogpu
import aogpu.reference as ref
from aogpu.grid import DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF, N_OCTANTS, OCTANT_SIGNS

from robust_helpers import (CELL, SEED_MAX, assert_encoded, encode_tolerance, assert_in_bracket, assert_volume_valid, ci,
                            coverage_grids, gpu_encode, gpu_sweep, lattice_bounds, lattice_soups,
                            resolutions_small, stress, sweep_tolerance)
from conftest import mesh_path

COMBINES = st.sampled_from(aogpu.grid.COMBINE_MODES)


# -- sweep and encode stages on random coverage grids -------------------------------------------
def check_sweep_stage(ctx, seeds: np.ndarray, combine: str, exclude_self: bool) -> None:
    swept = gpu_sweep(ctx, seeds, combine, exclude_self)
    assert np.all(np.isfinite(swept)) and swept.min() >= 0.0 and swept.max() <= 1.0
    expected = ref.sweep(seeds, combine, exclude_self)
    res = seeds.shape[:0:-1]
    np.testing.assert_allclose(swept, expected, rtol=0, atol=sweep_tolerance(res))
    if not exclude_self:
        # A swept value never falls below its own seed: v = w + (1 - w) C with C >= 0.
        assert np.all(swept >= seeds)
    data = gpu_encode(ctx, swept)
    assert_volume_valid(data, swept)
    assert_encoded(data, swept)


@ci(300)
@given(seeds=coverage_grids(), combine=COMBINES, exclude_self=st.booleans())
def test_sweep_and_encode_on_random_grids(ctx, seeds, combine, exclude_self):
    check_sweep_stage(ctx, seeds, combine, exclude_self)


@pytest.mark.stress
@stress(3000)
@given(seeds=coverage_grids(max_side=40), combine=COMBINES, exclude_self=st.booleans())
def test_sweep_and_encode_on_random_grids_stress(ctx, seeds, combine, exclude_self):
    check_sweep_stage(ctx, seeds, combine, exclude_self)


def check_sweep_monotone(ctx, seeds: np.ndarray, extra: np.ndarray, combine: str) -> None:
    """Raising seeds (what adding geometry does: seeds are a max) never lowers a swept value.

    Exact in real arithmetic: dv/dw = 1 - C >= 0 and dv/da = (1 - w) dC/da >= 0 (for Willmott
    dC/da = (1 - bc)/3 >= 0 as b, c <= 1). In float32, ``a + b + c - abc`` can round down by
    an ulp where ``abc`` rounds up, so the GPU is allowed ``sweep_tolerance``; the float64
    reference is held to 1e-12.
    """
    more = np.maximum(seeds, extra)
    res = seeds.shape[:0:-1]
    low, high = gpu_sweep(ctx, seeds, combine), gpu_sweep(ctx, more, combine)
    assert np.all(high >= low - sweep_tolerance(res)), float((low - high).max())
    rlow, rhigh = ref.sweep(seeds, combine), ref.sweep(more, combine)
    assert np.all(rhigh >= rlow - 1e-12)
    # W is the mean of the octants, so it is monotone too.
    assert np.all(gpu_encode(ctx, high)[..., 3] >= gpu_encode(ctx, low)[..., 3] - sweep_tolerance(res))


@ci(150)
@given(seeds=coverage_grids(max_side=14), data=st.data(), combine=COMBINES)
def test_more_coverage_never_lowers_occlusion(ctx, seeds, data, combine):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    extra = np.where(rng.random(seeds.shape) < 0.1, rng.random(seeds.shape) * SEED_MAX, 0.0)
    check_sweep_monotone(ctx, seeds, extra.astype(np.float32), combine)


# -- whole bakes of random lattice meshes --------------------------------------------------------
def bake_pair(ctx, vertices, faces, res, bounds, two_sided=False, combine="willmott"):
    gpu = aogpu.bake((vertices, faces), res, bounds=bounds, two_sided=two_sided, combine=combine,
                     keep_octants=True, context=ctx)
    cpu = ref.bake((vertices, faces), res, bounds=bounds, two_sided=two_sided, combine=combine,
                   keep_octants=True)
    return gpu, cpu


def check_bake(ctx, soup, res, two_sided, combine) -> None:
    vertices, faces = soup
    bounds = lattice_bounds(res)
    gpu, cpu = bake_pair(ctx, vertices, faces, res, bounds, two_sided, combine)
    assert_volume_valid(gpu.data, gpu.octants)
    # Lattice vertices make the coverage test exact on both sides, so the GPU seeds differ
    # from float64 only by the float32 normal (~1e-7); the sweep bound then applies.
    np.testing.assert_allclose(gpu.octants, cpu.octants, rtol=0, atol=sweep_tolerance(res) + 1e-6)
    assert_encoded(gpu.data, gpu.octants)
    again = aogpu.bake((vertices, faces), res, bounds=bounds, two_sided=two_sided, combine=combine,
                       keep_octants=True, context=ctx)
    assert np.array_equal(again.data, gpu.data) and np.array_equal(again.octants, gpu.octants), \
        "a second bake of the same input is not bit-identical"


@ci(200)
@given(data=st.data(), res=resolutions_small, two_sided=st.booleans(), combine=COMBINES)
def test_random_mesh_bakes_valid_deterministic_and_match_reference(ctx, data, res, two_sided, combine):
    check_bake(ctx, data.draw(lattice_soups(res)), res, two_sided, combine)


@pytest.mark.stress
@stress(1500)
@given(data=st.data(), res=st.tuples(st.integers(1, 24), st.integers(1, 24), st.integers(1, 24)),
       two_sided=st.booleans(), combine=COMBINES)
def test_random_mesh_bakes_stress(ctx, data, res, two_sided, combine):
    check_bake(ctx, data.draw(lattice_soups(res, max_faces=30)), res, two_sided, combine)


def check_adding_geometry(ctx, soup_a, soup_b, res) -> None:
    va, fa = soup_a
    vb, fb = soup_b
    bounds = lattice_bounds(res)
    both = (np.concatenate([va, vb]), np.concatenate([fa, fb + len(va)]))
    a = aogpu.bake((va, fa), res, bounds=bounds, keep_octants=True, context=ctx)
    ab = aogpu.bake(both, res, bounds=bounds, keep_octants=True, context=ctx)
    tol = sweep_tolerance(res)
    assert np.all(ab.octants >= a.octants - tol), float((a.octants - ab.octants).max())
    assert np.all(ab.W >= a.W - tol), float((a.W - ab.W).max())


@ci(150)
@given(data=st.data(), res=resolutions_small)
def test_adding_geometry_never_lowers_occlusion(ctx, data, res):
    check_adding_geometry(ctx, data.draw(lattice_soups(res)), data.draw(lattice_soups(res)), res)


@pytest.mark.stress
@stress(1000)
@given(data=st.data(), res=resolutions_small)
def test_adding_geometry_never_lowers_occlusion_stress(ctx, data, res):
    check_adding_geometry(ctx, data.draw(lattice_soups(res, 20)), data.draw(lattice_soups(res, 20)), res)


def mirror_octant(o: int, axis: int) -> int:
    """The octant whose sign vector is ``s_o`` with the sign on ``axis`` negated (bit ``axis``)."""
    mirrored = OCTANT_SIGNS[o] * np.where(np.arange(3) == axis, -1.0, 1.0)
    return int(np.flatnonzero((OCTANT_SIGNS == mirrored).all(axis=1))[0])


def test_mirror_octant_is_a_bit_flip():
    for axis in range(3):
        assert [mirror_octant(o, axis) for o in range(N_OCTANTS)] == [o ^ (1 << axis) for o in range(N_OCTANTS)]


def check_mirror(ctx, soup, res, axis: int, two_sided: bool) -> None:
    """Mirroring the mesh and its bounds on ``axis`` mirrors the volume.

    Cells map ``i -> n - 1 - i`` on that axis (array axis ``2 - axis``), octant ``o`` maps to
    ``o ^ (1 << axis)``, xyz's component on the axis changes sign and W stays. The winding is
    reversed so each face's normal is the mirror of the original one.
    """
    vertices, faces = soup
    bounds = lattice_bounds(res)
    centre = bounds.mean(axis=0)[axis]
    mv = vertices.copy()
    mv[:, axis] = 2.0 * centre - mv[:, axis]  # exact: dyadic values
    mf = faces[:, ::-1].copy()
    a = aogpu.bake((vertices, faces), res, bounds=bounds, two_sided=two_sided, keep_octants=True, context=ctx)
    b = aogpu.bake((mv, mf), res, bounds=bounds, two_sided=two_sided, keep_octants=True, context=ctx)
    perm = [mirror_octant(o, axis) for o in range(N_OCTANTS)]
    expected_oct = np.flip(a.octants[perm], axis=3 - axis)  # octant arrays are [o, z, y, x]
    # The voxeliser and the sweep see exactly mirrored float32 inputs and do the same
    # operations in the same order, so the octants are bit-identical.
    assert np.array_equal(b.octants, expected_oct)
    expected = np.flip(a.data, axis=2 - axis).copy()
    expected[..., axis] *= -1.0
    # Encode sums the octants in another order: both are within the encode tolerance.
    err = np.abs(b.data.astype(np.float64) - expected)
    assert np.all(err <= 2 * encode_tolerance(b.octants))


@ci(150)
@given(data=st.data(), res=resolutions_small, axis=st.integers(0, 2), two_sided=st.booleans())
def test_mirroring_mirrors_the_volume(ctx, data, res, axis, two_sided):
    check_mirror(ctx, data.draw(lattice_soups(res)), res, axis, two_sided)


@pytest.mark.stress
@stress(1000)
@given(data=st.data(), res=st.tuples(st.integers(1, 24), st.integers(1, 24), st.integers(1, 24)),
       axis=st.integers(0, 2), two_sided=st.booleans())
def test_mirroring_mirrors_the_volume_stress(ctx, data, res, axis, two_sided):
    check_mirror(ctx, data.draw(lattice_soups(res, 25)), res, axis, two_sided)


@ci(100)
@given(data=st.data(), res=resolutions_small,
       shift=st.tuples(st.integers(-4000, 4000), st.integers(-4000, 4000), st.integers(-4000, 4000)))
def test_translating_by_whole_cells_changes_nothing(ctx, data, res, shift):
    """Translating mesh and bounds by whole cells leaves the grid coordinates exactly equal
    (all values dyadic), so the volume is bit-identical."""
    vertices, faces = data.draw(lattice_soups(res))
    t = np.asarray(shift, dtype=np.float64) * CELL
    a = aogpu.bake((vertices, faces), res, bounds=lattice_bounds(res), context=ctx)
    b = aogpu.bake((vertices + t, faces), res, bounds=lattice_bounds(res) + t, context=ctx)
    assert np.array_equal(a.data, b.data)


def real_mesh(name: str = "spot") -> aogpu.Mesh:
    return aogpu.load_mesh(mesh_path(name))


def bake_checked(ctx, mesh, res, **kw) -> aogpu.AOVolume:
    """A GPU bake that must be valid and inside the float64 reference's bracket."""
    vol = aogpu.bake(mesh, res, context=ctx, keep_octants=True, **kw)
    assert_volume_valid(vol.data, vol.octants)
    assert_in_bracket(vol, aogpu.load_mesh(mesh), kw.get("two_sided", False), kw.get("combine", DEFAULT_COMBINE),
                      kw.get("exclude_self", DEFAULT_EXCLUDE_SELF))
    return vol


def moved(mesh: aogpu.Mesh, scale: float = 1.0, offset: float = 0.0) -> aogpu.Mesh:
    return aogpu.load_mesh((mesh.vertices * scale + offset, mesh.faces))


@pytest.mark.parametrize("offset", [1e5, -3.7e5])
def test_far_from_origin(ctx, offset):
    """A mesh moved 1e5 away, with its grown bounds, bakes the same volume: the grid
    coordinates are formed in float64 (relative error ~1e-11 at 1e5), so both bakes lie in
    the same float64 reference bracket and agree with each other closely."""
    m = real_mesh("spot")
    a = bake_checked(ctx, m, 32)
    b = bake_checked(ctx, moved(m, offset=offset), 32)
    np.testing.assert_allclose(b.bounds - offset, a.bounds, rtol=0, atol=1e-9 * abs(offset))
    # Measured on llvmpipe (spot, 32^3): octants agree to 1.2e-7, data to 9e-8; scaled: bit-identical.
    np.testing.assert_allclose(b.octants, a.octants, rtol=0, atol=1e-5)


@pytest.mark.parametrize("scale", [1e-300, 1e-6, 1e6, 1e140])
def test_extreme_scales(ctx, scale):
    """Scaling by 1e-6 or 1e6 (and on to 1e-300 and 1e140) changes grid coordinates only by
    float64 rounding. Before the fixes, 1e-300 underflowed in the area test, the normals and
    the bounds growth (zero-area error, NaN normals, empty bounds). Measured: bit-identical."""
    m = real_mesh("spot")
    a = bake_checked(ctx, m, 32)
    b = bake_checked(ctx, moved(m, scale=scale), 32)
    assert b.settings["dropped_faces"] == a.settings["dropped_faces"]
    np.testing.assert_allclose(b.octants, a.octants, rtol=0, atol=1e-5)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_planar_mesh(ctx, axis):
    """A flat mesh (zero extent on one axis) bakes: the grown bounds give that axis room."""
    rng = np.random.default_rng(axis)
    pts = rng.random((40, 3))
    pts[:, axis] = 0.25
    tri = np.arange(60).reshape(20, 3) % 40
    area = np.linalg.norm(np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]), axis=1)
    vol = bake_checked(ctx, (pts, tri[area > 1e-3]), 16)
    assert vol.bounds[1, axis] > vol.bounds[0, axis]
    assert vol.W.max() > 0.05
    with pytest.raises(aogpu.GridError, match="empty"):
        flat = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
        flat[1, axis] = 0.0
        aogpu.bake((pts, tri[area > 1e-3]), 16, bounds=flat, context=ctx)


def test_single_triangle_and_duplicates(ctx):
    """Duplicate faces change nothing (seeds are a max); so does listing a face rotated."""
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.2], [0.0, 1.0, 0.1]])
    one = bake_checked(ctx, (v, np.array([[0, 1, 2]])), 16)
    assert one.W.max() > 0
    dup = aogpu.bake((v, np.array([[0, 1, 2]] * 7)), 16, context=ctx, keep_octants=True)
    assert np.array_equal(dup.data, one.data)
    rot = aogpu.bake((v, np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])), 16, context=ctx, keep_octants=True)
    assert np.array_equal(rot.octants, one.octants)


def test_overlapping_faces(ctx):
    """Coplanar overlapping faces and a face crossing another stay valid and in the bracket,
    and never lower the occlusion of the first face alone."""
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.2], [0.0, 1.0, 0.1],
                  [0.5, 0.5, 0.15], [1.0, 1.0, 0.3], [0.2, 0.9, 0.11], [0.5, 0.0, -0.5]])
    first = (v, np.array([[0, 1, 2]]))
    bounds = [[-0.5, -0.5, -1.0], [1.5, 1.5, 1.0]]
    alone = bake_checked(ctx, first, 16, bounds=bounds)
    many = bake_checked(ctx, (v, np.array([[0, 1, 2], [3, 4, 5], [0, 3, 2], [6, 4, 2]])), 16, bounds=bounds)
    assert np.all(many.octants >= alone.octants - sweep_tolerance((16, 16, 16)))


def test_sliver_and_huge_triangles(ctx):
    """Long slivers (aspect 1e5) and a triangle 100x larger than the grid stay finite and in
    the reference bracket (explicit bounds; the huge one cuts through the whole grid)."""
    bounds = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
    sliver = np.array([[0.05, 0.5, 0.5], [0.95, 0.5 + 1e-5, 0.5], [0.05, 0.5, 0.5 + 1e-5]])
    huge = np.array([[-50.0, -50.0, 0.37], [150.0, -50.0, 0.41], [-50.0, 150.0, 0.45]])
    for tri in (sliver, huge):
        vol = bake_checked(ctx, (tri, np.array([[0, 1, 2]])), 24, bounds=bounds)
        assert vol.W.max() > 0


@pytest.mark.parametrize("res", [1, 2, (17, 33, 9), (1, 1, 64), (64, 1, 1), (3, 40, 2)])
def test_small_odd_and_non_cubic_resolutions(ctx, res):
    vol = bake_checked(ctx, real_mesh("spot"), res)
    nx, ny, nz = aogpu.grid.parse_resolution(res)
    assert vol.data.shape == (nz, ny, nx, 4)


@pytest.mark.parametrize("fill", [0.0, SEED_MAX, 1.0])
def test_solid_and_empty_grids(ctx, fill):
    res = (19, 23, 17)
    seeds = np.full((N_OCTANTS, 17, 23, 19), fill, dtype=np.float32)
    swept = gpu_sweep(ctx, seeds, "willmott", exclude_self=False)  # the published recurrence
    data = gpu_encode(ctx, swept)
    assert_volume_valid(data, swept)
    if fill == 0.0:  # nothing at all: exactly zero, and the direction guard gives no NaN
        assert not swept.any() and not data.any()
    elif fill == 1.0:  # v = 1 + 0 * C: exactly 1 everywhere, D = 0, W = 1
        assert np.all(swept == 1.0) and np.all(data[..., 3] == 1.0) and not data[..., :3].any()
    else:
        np.testing.assert_allclose(swept, ref.sweep(seeds, "willmott", False), rtol=0, atol=sweep_tolerance(res))


@pytest.mark.parametrize("res", [(256, 1, 1), (1, 256, 1), (1, 1, 256), (256, 8, 8), (8, 8, 256),
                                 (256, 256, 1), (2048, 40, 1)])
def test_long_sweeps_do_not_underflow_badly(ctx, res):
    """A single seed decays by 1/3 per step along a line (C(a,0,0) = a/3) and reaches float32's
    denormals after ~80 cells and zero after ~95. The GPU may flush denormals; what matters is
    no NaN, no negative value and an absolute error below float32's smallest normal."""
    nx, ny, nz = res
    seeds = np.zeros((N_OCTANTS, nz, ny, nx), dtype=np.float32)
    seeds[:, 0, 0, 0] = SEED_MAX
    seeds[:, -1, -1, -1] = SEED_MAX
    swept = gpu_sweep(ctx, seeds)
    assert np.all(np.isfinite(swept)) and swept.min() >= 0.0
    expected = ref.sweep(seeds)
    np.testing.assert_allclose(swept, expected, rtol=0, atol=sweep_tolerance(res))
    small = expected < np.finfo(np.float32).tiny
    assert np.all(np.abs(swept[small] - expected[small]) < np.finfo(np.float32).tiny)


def test_long_sweep_at_the_storage_limit(ctx):
    """256 x 256 x 64 is the largest grid llvmpipe's 128 MiB storage blocks hold (the seeds' 8 x 4
    bytes a cell). Octant 7 fills the last eighth of the buffer and of the octant textures, so its
    far corner is the last value the shaders read and write. Rows this long also need the sweep split into dispatches:
    llvmpipe stops any shader loop after 65535 iterations, which left whole rows unwritten
    (zeros) at 256 x 256 before. Octants 0 and 7 are checked against the full float64 sweep."""
    from aogpu.reference.sweep import COMBINE_FUNCTIONS, sweep_positive

    res = (256, 256, 64)
    nx, ny, nz = res
    if 32 * nx * ny * nz > ctx.max_storage_block_size:
        pytest.skip("device storage blocks are smaller than 128 MiB")
    rng = np.random.default_rng(7)
    seeds = np.where(rng.random((N_OCTANTS, nz, ny, nx), dtype=np.float32) < 0.002,
                     np.float32(SEED_MAX), np.float32(0.0))
    swept = gpu_sweep(ctx, seeds, "willmott", exclude_self=False)  # the published recurrence
    assert np.all(np.isfinite(swept)) and swept.min() >= 0.0 and swept.max() <= 1.0
    assert np.all(swept >= seeds)
    fn = COMBINE_FUNCTIONS["willmott"]
    tol = sweep_tolerance(res)
    np.testing.assert_allclose(swept[7], sweep_positive(seeds[7].astype(np.float64), fn), rtol=0, atol=tol)
    expected0 = np.flip(sweep_positive(np.flip(seeds[0], axis=(0, 1, 2)).astype(np.float64), fn), axis=(0, 1, 2))
    np.testing.assert_allclose(swept[0], expected0, rtol=0, atol=tol)
    assert swept[7, -1, -1, -1] > 0.1  # the far corner saw the sweep, not a zero read
    # 4,194,304 cells are 65536 work groups of 64 for the encode: one more than a 1D dispatch
    # may have. That dispatch failed and left the whole texture zero; it is 2D now.
    data = gpu_encode(ctx, swept)
    np.testing.assert_allclose(data[..., 3], swept.mean(axis=0, dtype=np.float64), rtol=0, atol=2.0**-20)


# -- engine bit depths ----------------------------------------------------------------------------
@st.composite
def directed_solid_angles(draw):
    """(N, 4) float32 valid texels: W in [0, 1], |xyz| <= W, with the range's edges mixed in."""
    n = draw(st.integers(1, 64))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    w = rng.choice([0.0, 1.0, 1e-8, 0.5 / 255, rng.random()], size=n)
    w = np.where(rng.random(n) < 0.5, rng.random(n), w)
    frac = np.where(rng.random(n) < 0.3, 1.0, rng.random(n))
    axis_aligned = rng.random(n) < 0.2  # xyz exactly +-W on one axis: the packings' edges
    direction[axis_aligned] = np.eye(3)[rng.integers(0, 3, axis_aligned.sum())] * rng.choice([-1, 1], (axis_aligned.sum(), 1))
    xyz = direction * (w * frac)[:, None]
    return np.concatenate([xyz, w[:, None]], axis=1).astype(np.float32)


@ci(300)
@given(texels=directed_solid_angles())
def test_rgba8_round_trip(texels):
    """RGBA8 UNORM: xyz * 0.5 + 0.5 and W rounded to the nearest 1/255, so unpacking is off by
    at most 1/255 on xyz (the factor 2 of the remap) and 0.5/255 on W, never wraps (-1 -> 0,
    +1 -> 255, W = 1 -> 255) and never makes a NaN."""
    from aogpu.encode import pack_rgba8, unpack_rgba8

    packed = pack_rgba8(texels)
    assert packed.dtype == np.uint8
    back = unpack_rgba8(packed)
    assert np.all(np.isfinite(back))
    err = np.abs(back.astype(np.float64) - texels)
    assert np.all(err[:, :3] <= 1.0 / 255 + 1e-6) and np.all(err[:, 3] <= 0.5 / 255 + 1e-7)
    assert np.all(packed[:, :3][texels[:, :3] == 1.0] == 255) and np.all(packed[:, :3][texels[:, :3] == -1.0] == 0)
    assert np.all(packed[:, 3][texels[:, 3] == 1.0] == 255) and np.all(packed[:, 3][texels[:, 3] == 0.0] == 0)
    # No wrap-around: the packing is monotone in each channel.
    order = np.argsort(texels[:, 3], kind="stable")
    assert np.all(np.diff(packed[order, 3].astype(int)) >= 0)


@ci(300)
@given(texels=directed_solid_angles())
def test_rgba16f_round_trip(texels):
    """RGBA16F keeps 11 significant bits: relative error <= 2^-11 in the normal range and
    <= 2^-25 absolute below 2^-14 (float16 subnormals); no Inf or NaN for values in [-1, 1]."""
    from aogpu.encode import pack_rgba16f

    half = pack_rgba16f(texels)
    assert half.dtype == np.float16 and np.all(np.isfinite(half))
    err = np.abs(half.astype(np.float64) - texels)
    assert np.all(err <= np.maximum(2.0**-11 * np.abs(texels), 2.0**-25))
    # Rounding keeps the range: |xyz| <= W still holds to float16 precision.
    h = half.astype(np.float64)
    assert np.all(np.linalg.norm(h[:, :3], axis=1) <= h[:, 3] * (1 + 2.0**-9) + 2.0**-24)


def test_storage_precision_drift_of_the_evaluated_occlusion(ctx):
    """The AO term evaluated from RGBA16F- and RGBA8-rounded volumes versus RGBA32F.

    Bounds (from the per-texel error and trilinear weights summing to 1, times the form
    factor's sensitivity, which is below 2 per unit of xyz or W): fp16 <= 2e-3, RGBA8 <= 2e-2.
    Measured on llvmpipe (spot, 32^3, 20k points 0.01 off the surface, random normals): fp16
    max 4.3e-4, mean 5.9e-5 (texels 2.4e-4); RGBA8 max 6.5e-3, mean 1.2e-3 (texels 3.9e-3).
    """
    from aogpu.encode import pack_rgba8, pack_rgba16f, unpack_rgba8

    m = real_mesh("spot")
    vol = aogpu.bake(m, 32, context=ctx)
    rng = np.random.default_rng(3)
    tri = m.triangles[rng.integers(0, len(m.faces), 20000)]
    bary = rng.dirichlet([1, 1, 1], 20000)
    normals = rng.normal(size=(20000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = np.einsum("nk,nkc->nc", bary, tri) + 0.01 * normals
    full = vol.occlusion(points, normals)
    f16 = aogpu.AOVolume(pack_rgba16f(vol.data).astype(np.float32), vol.bounds).occlusion(points, normals)
    u8 = aogpu.AOVolume(unpack_rgba8(pack_rgba8(vol.data)), vol.bounds).occlusion(points, normals)
    assert np.all(np.isfinite(f16)) and np.all(np.isfinite(u8))
    assert np.abs(f16 - full).max() <= 2e-3
    assert np.abs(u8 - full).max() <= 2e-2


@pytest.mark.parametrize("res", [(1, 1, 1), (256, 256, 256), (2048, 2048, 1), (2048, 3, 2048), (7, 300, 5)])
def test_sweep_chunks_cover_every_diagonal_within_the_loop_limit(res):
    """The dispatch chunks tile the anti-diagonals 0 .. ny + nz - 2 in order, and no
    invocation of a chunk runs more loop iterations than llvmpipe's 65535."""
    from aogpu.sweep import _local_size, diagonal_chunks

    grid = aogpu.grid.Grid.make([[0, 0, 0], [1, 1, 1]], res)
    nx, ny, nz = res
    local = _local_size(grid)
    chunks = diagonal_chunks(grid, local)
    assert chunks[0][0] == 0 and chunks[-1][1] == ny + nz - 1
    assert all(a[1] == b[0] for a, b in zip(chunks, chunks[1:]))
    rows_per_invocation = -(-min(ny, nz) // local)
    for d0, d1 in chunks:
        # d loop + zf loop tests + x loop, per invocation
        assert (d1 - d0) * (1 + rows_per_invocation * (nx + 1) + 1) < 65535
