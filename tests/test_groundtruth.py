"""Ground truth: winding numbers, the Monte-Carlo AO estimator, receivers, the cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from aogpu import groundtruth as gt
from aogpu.mesh import load_mesh

# embreex is in the test extra: a missing Embree is a broken install, so these fail rather than skip.


def _sphere(radius=1.0):
    s = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    return load_mesh((np.asarray(s.vertices), np.asarray(s.faces)))


def test_winding_number_closed_sphere(rng):
    m = _sphere()
    inside = rng.normal(size=(50, 3))
    inside *= (0.9 * rng.random((50, 1))) / np.linalg.norm(inside, axis=1, keepdims=True)
    outside = rng.normal(size=(50, 3))
    outside *= (1.1 + rng.random((50, 1))) / np.linalg.norm(outside, axis=1, keepdims=True)
    w = gt.winding_numbers(m.vertices, m.faces, np.concatenate([inside, outside]))
    np.testing.assert_allclose(w[:50], 1.0, atol=1e-9)
    np.testing.assert_allclose(w[50:], 0.0, atol=1e-9)


def test_winding_number_open_hemisphere_is_half_at_centre():
    s = trimesh.creation.icosphere(subdivisions=3)
    keep = s.triangles_center[:, 2] > 0  # upper half only: an open cap
    m = load_mesh((np.asarray(s.vertices), np.asarray(s.faces)[keep]))
    w = gt.winding_numbers(m.vertices, m.faces, np.array([[0.0, 0.0, 0.0]]))
    # The cut is not exactly the equator on an icosphere; the solid angle of the kept cap decides.
    assert 0.4 < w[0] < 0.6


def test_ao_under_a_disc_matches_the_form_factor():
    # A disc of radius r at height h above a receiver facing it: AO = r^2 / (r^2 + h^2).
    r, h = 1.0, 0.7
    disc = trimesh.creation.cylinder(radius=r, height=1e-3, sections=256)
    disc.apply_translation([0, 0, h])
    m = load_mesh(disc)
    inter = gt.embree_intersector(m)
    ao, se = gt.ambient_occlusion(inter, np.zeros((4, 3)), np.tile([0.0, 0.0, 1.0], (4, 1)), rays=2048, seed=3)
    expected = r * r / (r * r + h * h)
    assert np.all(np.abs(ao - expected) < 4 * np.maximum(se, 0.005) + 0.005)
    # Facing away from the disc, nothing is hit.
    ao_down, _ = gt.ambient_occlusion(inter, np.zeros((4, 3)), np.tile([0.0, 0.0, -1.0], (4, 1)), rays=256)
    np.testing.assert_array_equal(ao_down, 0.0)


def test_cosine_directions_are_cosine_distributed(rng):
    n = np.tile([0.0, 1.0, 0.0], (1, 1))
    d = gt.stratified_cosine_directions(n, 32, 32, rng)[0]
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    cos = d[:, 1]
    assert cos.min() >= 0.0
    # E[cos] under pdf cos/pi over the hemisphere is 2/3.
    assert abs(cos.mean() - 2.0 / 3.0) < 0.01


def test_receivers_classes_and_outside(shared_meshes):
    m = load_mesh(shared_meshes / "spot.obj")
    rec = gt.make_receivers(m, gt.MESH_UP["spot"], 100, seed=1)
    assert set(rec) == set(gt.RECEIVER_CLASSES)
    for p, n in rec.values():
        assert p.shape == n.shape == (100, 3)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    ground_p, ground_n = rec["ground"]
    np.testing.assert_allclose(ground_n, np.tile([0.0, 1.0, 0.0], (100, 1)))
    assert np.all(ground_p[:, 1] >= m.bounds[0, 1])
    w = gt.winding_numbers(m.vertices, m.faces, rec["air"][0])
    assert np.all(np.abs(w) < 0.5)


def test_up_axes_stated_for_every_shared_mesh(shared_meshes):
    for path in shared_meshes.glob("*.obj"):
        assert path.stem in gt.MESH_UP, f"no up axis for {path.stem}"
    with pytest.raises(Exception, match="up axis"):
        gt.parse_up("sideways")


def test_cache_round_trip_and_key(tmp_path):
    m = _sphere()
    a = gt.ground_truth(m, "+z", count=20, rays=32, cache=tmp_path)
    assert not a.cached and len(list(tmp_path.glob("groundtruth-*.npz"))) == 1
    b = gt.ground_truth(m, "+z", count=20, rays=32, cache=tmp_path)
    assert b.cached and b.key == a.key
    for c in gt.RECEIVER_CLASSES:
        np.testing.assert_array_equal(a.classes[c].ao, b.classes[c].ao)
    c = gt.ground_truth(m, "+z", count=20, rays=64, cache=tmp_path)
    assert not c.cached and c.key != a.key
    # Receivers inside a closed sphere see everything; the estimate says so exactly.
    inter = gt.embree_intersector(m)
    ao, _ = gt.ambient_occlusion(inter, np.zeros((3, 3)), np.eye(3), rays=64)
    np.testing.assert_array_equal(ao, 1.0)
    assert math.isfinite(a.classes["air"].stderr.mean())


def test_rays_go_through_embree():
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    assert isinstance(gt.embree_intersector(_sphere()), RayMeshIntersector)
