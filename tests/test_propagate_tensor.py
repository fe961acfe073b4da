"""The area-tensor prototype of the solid-angle propagation (numpy only, no GPU)."""

import numpy as np
import pytest
import trimesh

from aogpu.bench.plate import plate_form_factor
from aogpu.errors import GridError
from aogpu.grid import Grid
from aogpu.reference import bake as reference_bake
from aogpu.reference import propagate as axes
from aogpu.reference import propagate_tensor as tensor
from aogpu.voxelize import grid_vertices


def _summary(parts: np.ndarray) -> np.ndarray:
    """One source's tensor channels (1, 16) from the area vectors (P, 3) of its parts."""
    s = np.linalg.norm(parts, axis=1)
    v = np.zeros((1, tensor.TENSOR_CHANNELS))
    v[0, 4:7] = (parts * parts / s[:, None]).sum(0)
    v[0, 7] = s.sum()
    v[0, 8] = (parts[:, 0] * parts[:, 1] / s).sum()
    v[0, 9] = (parts[:, 0] * parts[:, 2] / s).sum()
    v[0, 10] = (parts[:, 1] * parts[:, 2] / s).sum()
    return v


def test_projected_area_is_exact_for_parallel_parts_and_a_bound_otherwise():
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = rng.normal(size=3)
        a = rng.normal(size=3)
        # One plane, and the two sides of a sheet (a, -a) with some more parallel pieces.
        for parts in (a[None], np.stack([a, -a, 0.5 * a])):
            exact = np.abs(parts @ u).sum()
            assert tensor.projected_area(_summary(parts), u[None])[0] == pytest.approx(exact, rel=1e-9)
        parts = rng.normal(size=(int(rng.integers(2, 9)), 3))
        exact = np.abs(parts @ u).sum()
        bound = tensor.projected_area(_summary(parts), u[None])[0]
        assert bound >= exact * (1 - 1e-12)


def test_a_two_sided_sheet_projects_its_area_once_per_side():
    # A tilted sheet's two faces in one cell: the axes summary sees sum_a |a_a||u_a| per side,
    # the tensor |a.u|, which is the truth.
    a = np.array([0.0, np.cos(np.radians(30)), np.sin(np.radians(30))])
    u = np.array([0.3, -1.0, 0.4])
    u /= np.linalg.norm(u)
    w, den, face = u[None] * 2.0, np.full((1, 3), 8.0), np.ones(3)
    k = face * w / den
    values_axes = np.zeros((1, 12))
    values_axes[0, 0:3] = np.maximum(a, 0) + np.maximum(-a, 0)   # both faces: P+ and P-
    values_axes[0, 4:7] = np.maximum(a, 0) + np.maximum(-a, 0)
    front_axes, back_axes = axes.axes_facing(values_axes, k, w, den, face)
    values = _summary(np.stack([a, -a]))
    front, back = tensor.tensor_facing(values, k, w, den, face)
    truth = abs(a @ w[0]) / den[0, 0]
    assert front[0] == pytest.approx(truth) and back[0] == pytest.approx(truth)
    assert front_axes[0] == pytest.approx((np.abs(a) * np.abs(w[0])).sum() / den[0, 0])
    assert front_axes[0] > 1.2 * truth


def test_seeds_keep_the_surface_area_and_pooling_adds_it():
    box = trimesh.creation.box((1.0, 0.6, 0.8))
    box.apply_translation([0.13, -0.07, 0.21])
    grid = Grid.make([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]], 8)
    seeds = tensor.tensor_seeds(grid, grid_vertices(grid, box), np.asarray(box.faces))
    # S: every part's area, in grid units (cells of 0.25; float32 vertices)
    assert seeds[..., 7].sum() == pytest.approx(box.area / 0.25 ** 2, rel=1e-6)
    assert np.abs(seeds[..., 0:3].sum(axis=(0, 1, 2))).max() < 1e-9    # a closed mesh has no net area
    pooled = tensor.pool_tensor(seeds)
    # In units of the coarse face: a quarter of the fine sums.
    assert pooled[..., 4:12].sum(axis=(0, 1, 2)) == pytest.approx(0.25 * seeds[..., 4:12].sum(axis=(0, 1, 2)))
    two = tensor.tensor_seeds(grid, grid_vertices(grid, box), np.asarray(box.faces), two_sided=True)
    assert np.array_equal(two[..., 4:12], 2.0 * seeds[..., 4:12]) and not two[..., 0:3].any()


def test_reference_bake_with_the_tensor_summary():
    # The plate test's plate at h = 0.5 (its bounds, 32^3): within the plate goal's 0.03 of the
    # form factor at the receiver, falling away from the plate, and pointing at it. The tensor
    # is the reference's default (what the GPU bakes); the per-axis summary is recorded as such.
    box = trimesh.creation.box((1.0, 0.02, 1.0))
    box.apply_translation([0.0, 0.5, 0.0])
    bounds = [[-2, -0.5, -2], [2, 2.5, 2]]
    vol = reference_bake(box, 32, bounds=bounds, propagation="solid-angle")
    assert "summary" not in vol.settings and np.isfinite(vol.data).all()
    np.testing.assert_array_equal(vol.data, reference_bake(box, 32, bounds=bounds, propagation="solid-angle",
                                                           summary="tensor").data)
    assert reference_bake(box, 8, bounds=bounds, propagation="solid-angle", summary="axes").settings["summary"] == "axes"
    up = np.array([[0.0, 1.0, 0.0]])
    occ = [vol.occlusion(np.array([[0.0, y, 0.0]]), up)[0] for y in (0.25, 0.0, -0.25)]
    assert occ[1] == pytest.approx(plate_form_factor(0.5), abs=0.03)
    assert occ[0] > occ[1] > occ[2] > 0.0
    centre = vol.data[16, 5, 16]
    assert centre[1] > 0.95 * np.linalg.norm(centre[:3])


@pytest.mark.parametrize("kwargs, words", [
    ({"propagation": "solid-angle", "summary": "bogus"}, "summary must be one of"),
    ({"summary": "axes"}, "propagation='solid-angle'"),
])
def test_reference_bake_refuses_a_bad_summary(kwargs, words):
    with pytest.raises(GridError, match=words):
        reference_bake(trimesh.creation.box(), 8, **kwargs)
