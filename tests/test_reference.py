"""The numpy reference against independent, deliberately naive checks (no GPU)."""

from __future__ import annotations

import numpy as np
import pytest

from aogpu import evaluate
from aogpu.grid import DIRECTION_EPSILON, OCTANT_SIGNS, Grid, combine_lambda
from aogpu.reference import encode, sweep, triangles_touch_boxes, voxelize
from aogpu.reference.sweep import COMBINE_FUNCTIONS


def naive_sweep(seeds: np.ndarray, combine, exclude_self: bool = False) -> np.ndarray:
    """Triple loop in the traversal order of the reference C++ tool; with ``exclude_self``
    each cell reports C(a', b', c') of its neighbours' full values (Willmott's variant)."""
    _, nz, ny, nx = seeds.shape
    out = np.zeros(seeds.shape)
    seen_out = np.zeros(seeds.shape)
    for o in range(8):
        sx, sy, sz = OCTANT_SIGNS[o].astype(int)
        xs = range(nx) if sx > 0 else range(nx - 1, -1, -1)
        ys = range(ny) if sy > 0 else range(ny - 1, -1, -1)
        zs = range(nz) if sz > 0 else range(nz - 1, -1, -1)
        for z in zs:
            for y in ys:
                for x in xs:
                    def up(zz, yy, xx):
                        inside = 0 <= zz < nz and 0 <= yy < ny and 0 <= xx < nx
                        return out[o, zz, yy, xx] if inside else 0.0
                    a, b, c = up(z, y, x - sx), up(z, y - sy, x), up(z - sz, y, x)
                    w = seeds[o, z, y, x]
                    seen_out[o, z, y, x] = combine(a, b, c)
                    out[o, z, y, x] = w + (1 - w) * seen_out[o, z, y, x]
    return seen_out if exclude_self else out


@pytest.mark.parametrize("exclude_self", [False, True])
@pytest.mark.parametrize("combine", sorted(COMBINE_FUNCTIONS))
@pytest.mark.parametrize("shape", [(3, 4, 5), (1, 1, 6), (2, 7, 1), (20, 20, 20)])
def test_sweep_matches_naive_loops(rng, combine, shape, exclude_self):
    seeds = rng.uniform(0, 1, (8,) + shape) * (rng.uniform(0, 1, (8,) + shape) < 0.3)
    fn = COMBINE_FUNCTIONS[combine]
    if combine == "scaled":  # lambda = min(1, 16 / N): 1 below 16 cells, 0.8 at 20^3
        lam = combine_lambda(shape[::-1])
        assert lam == pytest.approx(0.8 if shape == (20, 20, 20) else 1.0, rel=1e-12)
        fn = lambda a, b, c: (a + b + c - lam * a * b * c) / 3.0  # noqa: E731
    np.testing.assert_allclose(sweep(seeds, combine, exclude_self), naive_sweep(seeds, fn, exclude_self),
                               rtol=0, atol=1e-12)


def test_sweep_carries_occlusion_along_the_octant_sign():
    seeds = np.zeros((8, 5, 5, 5))
    seeds[:, 2, 2, 2] = 1.0
    v = sweep(seeds)
    for o in range(8):
        sx, sy, sz = OCTANT_SIGNS[o].astype(int)
        downstream = v[o, 2 + sz, 2 + sy, 2 + sx]
        upstream = v[o, 2 - sz, 2 - sy, 2 - sx]
        assert downstream > 0 and upstream == 0


def test_encode_points_toward_the_occluders():
    v = np.zeros((8, 1, 1, 1))
    v[5] = 0.8  # octant 5 = (+x, -y, +z) carries occlusion from the (-x, +y, -z) side
    d = encode(v)[0, 0, 0]
    np.testing.assert_allclose(d[3], 0.1)
    np.testing.assert_allclose(d[:3], -OCTANT_SIGNS[5] / np.sqrt(3) * 0.1)


def test_encode_isotropic_cell_has_no_direction_and_no_nan():
    d = encode(np.full((8, 2, 2, 2), 0.5))
    assert np.all(np.isfinite(d))
    np.testing.assert_array_equal(d[..., :3], 0.0)
    np.testing.assert_allclose(d[..., 3], 0.5)


def test_encode_small_direction_is_scaled_continuously():
    v = np.full((8, 1, 1, 1), 0.5)
    v[0] += DIRECTION_EPSILON / 10
    d = encode(v)[0, 0, 0]
    # |D| = sqrt(3) * eps / 10, so xyz is W * |D| / eps long: shrunk, not blown up to W.
    np.testing.assert_allclose(np.linalg.norm(d[:3]), d[3] * np.sqrt(3) / 10, rtol=1e-6)
    np.testing.assert_allclose(d[:3] / np.linalg.norm(d[:3]), -OCTANT_SIGNS[0] / np.sqrt(3), rtol=1e-6)


def test_box_overlap_agrees_with_dense_sampling(rng):
    # Any sampled point of the triangle inside the closed box proves overlap; the test must
    # never deny such a pair. A margin-grown box must contain every pair the test accepts
    # only when some point of the triangle is near it, checked with dense samples too.
    n = 3000
    tri = rng.uniform(-1.5, 1.5, (n, 3, 3))
    centers = np.zeros((n, 3))
    hits = triangles_touch_boxes(tri, centers)
    u, v = np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41))
    keep = (u + v) <= 1
    bary = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], axis=1)
    pts = np.einsum("sk,nkc->nsc", bary, tri)
    inside = np.all(np.abs(pts) <= 0.5, axis=2).any(axis=1)
    near = np.all(np.abs(pts) <= 0.5 + 0.1, axis=2).any(axis=1)
    assert np.all(hits[inside]), "a triangle with a point in the box was rejected"
    assert np.all(near[hits]), "a triangle nowhere near the box was accepted"
    assert 0.1 < hits.mean() < 0.9


def test_voxelize_plane_on_cell_boundary_covers_both_sides():
    grid = Grid.make([[0, 0, 0], [4, 4, 4]], 4)
    verts = np.array([[0.2, 0.2, 2.0], [3.8, 0.2, 2.0], [0.2, 3.8, 2.0]])
    seeds, covered = voxelize(grid, verts, np.array([[0, 1, 2]]), np.array([[0, 0, 1.0]]))
    assert covered[1].any() and covered[2].any()
    assert not covered[0].any() and not covered[3].any()
    # Normal +z: octants with s_z = +1 get 1/sqrt(3), the others nothing.
    for o in range(8):
        expect = 1 / np.sqrt(3) if OCTANT_SIGNS[o, 2] > 0 else 0.0
        np.testing.assert_allclose(seeds[o][covered], expect)


def test_voxelize_two_sided_seeds_back_faces():
    grid = Grid.make([[0, 0, 0], [2, 2, 2]], 2)
    verts = np.array([[0.1, 0.1, 0.5], [1.9, 0.1, 0.5], [0.1, 1.9, 0.5]])
    n = np.array([[0, 0, 1.0]])
    one, _ = voxelize(grid, verts, np.array([[0, 1, 2]]), n)
    two, _ = voxelize(grid, verts, np.array([[0, 1, 2]]), n, two_sided=True)
    assert one[0].max() == 0 and two[0].max() > 0  # octant 0 = (-,-,-)
    np.testing.assert_allclose(two.max(axis=(1, 2, 3)), 1 / np.sqrt(3))


# -- evaluation ------------------------------------------------------------------------------
def monte_carlo_cap_form_factor(cos_theta: float, cos_alpha: float, n: int, rng) -> float:
    """(1/pi) * integral over the cap of max(0, n.w), by uniform sphere sampling."""
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    axis = np.array([np.sqrt(1 - cos_theta ** 2), 0.0, cos_theta])  # normal is +z
    in_cap = w @ axis >= cos_alpha
    return float(np.mean(np.maximum(w[:, 2], 0) * in_cap) * 4.0)  # 4 pi / pi


@pytest.mark.parametrize("cos_theta", [1.0, 0.7, 0.2, 0.0, -0.3, -0.9])
@pytest.mark.parametrize("cos_alpha", [0.95, 0.6, 0.1, 0.0, -0.4, -0.9])
def test_cap_form_factor_matches_monte_carlo(rng, cos_theta, cos_alpha):
    mc = monte_carlo_cap_form_factor(cos_theta, cos_alpha, 400_000, rng)
    # 4e5 samples: the estimator's standard error is below 1.6e-3.
    assert abs(float(evaluate.cap_form_factor(cos_theta, cos_alpha)) - mc) < 6e-3


def test_cap_form_factor_closed_cases():
    ct = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(evaluate.cap_form_factor(ct, 0.0), (1 + ct) / 2, atol=1e-12)  # hemisphere
    np.testing.assert_allclose(evaluate.cap_form_factor(ct, -1.0), 1.0, atol=1e-12)  # whole sphere
    np.testing.assert_allclose(evaluate.cap_form_factor(ct, 1.0), 0.0, atol=1e-12)  # empty cap
    np.testing.assert_allclose(evaluate.cap_form_factor(0.9, 0.8), 0.9 * 0.36)  # above the horizon


def test_cap_form_factor_is_continuous_and_monotone():
    ca = np.linspace(-1, 1, 2001)
    for ct in (-0.8, 0.0, 0.5, 1.0):
        ff = evaluate.cap_form_factor(ct, ca)
        assert np.all(np.diff(ff) <= 1e-12), "a bigger cap must not occlude less"
        assert np.max(np.abs(np.diff(ff))) < 5e-3
    ct = np.linspace(-1, 1, 2001)
    for cos_alpha in (-0.5, 0.3, 0.9):
        ff = evaluate.cap_form_factor(ct, cos_alpha)
        assert np.all(np.diff(ff) >= -1e-12), "a cap nearer the normal must not occlude less"


def test_directed_occlusion_mean_over_normals_is_w(rng):
    # Both the cap and the uniform model spread occlusion W over the sphere, so averaging
    # the hemisphere term over all normals gives back W.
    n = rng.normal(size=(200_000, 3))
    for w, r in [(0.1, 1.0), (0.45, 1.0), (0.8, 1.0), (0.3, 0.4)]:
        d = np.array([0.3, -0.5, 0.8])
        dsa = np.tile(np.append(d / np.linalg.norm(d) * w * r, w), (len(n), 1))
        assert abs(evaluate.directed_occlusion(dsa, n).mean() - w) < 5e-3


def test_directed_occlusion_guards():
    dsa = np.array([[0, 0, 0, 0.3], [0.3, 0, 0, 0.3], [0, 0, 0, 0], [0.2, 0, 0, 0.3]])
    n = np.array([[0, 0, 1.0], [0, 0, 0], [1, 0, 0], [1, 0, 0]])
    out = evaluate.directed_occlusion(dsa, n)
    np.testing.assert_allclose(out[:3], [0.3, 0.3, 0.0])
    assert 0.3 < out[3] <= 1 and np.all(np.isfinite(out))


def test_trilinear_sampling_like_gl_linear():
    data = np.arange(2 * 3 * 4 * 4, dtype=float).reshape(2, 3, 4, 4)
    nz, ny, nx = data.shape[:3]
    centers = np.array([[(1 + 0.5) / nx, (2 + 0.5) / ny, (0 + 0.5) / nz]])
    np.testing.assert_allclose(evaluate.sample_trilinear(data, centers)[0], data[0, 2, 1])
    between = np.array([[(1 + 1.0) / nx, (2 + 0.5) / ny, (0 + 0.5) / nz]])
    np.testing.assert_allclose(evaluate.sample_trilinear(data, between)[0], (data[0, 2, 1] + data[0, 2, 2]) / 2)
    corner = np.array([[0.0, 0.0, 0.0]])  # clamps to the edge texel
    np.testing.assert_allclose(evaluate.sample_trilinear(data, corner)[0], data[0, 0, 0])


def test_points_outside_the_volume_get_zero():
    data = np.zeros((2, 2, 2, 4))
    data[..., 3] = 0.5
    bounds = np.array([[0, 0, 0], [1, 1, 1.0]])
    pts = np.array([[0.5, 0.5, 0.5], [1.01, 0.5, 0.5], [-1, -1, -1]])
    normals = np.tile([0, 0, 1.0], (3, 1))
    out = evaluate.volume_occlusion(data, bounds, pts, normals, border_fade_texels=0.0, normal_offset_texels=0.0)
    np.testing.assert_allclose(out, [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(evaluate.volume_occlusion(data, bounds, pts, normals)[1:], 0.0)
