"""The solid-angle zones composed near to far by visibility (numpy prototype, no GPU):
``composition="visibility"`` of :func:`aogpu.reference.bake`, :mod:`aogpu.reference.propagate_visibility`."""

import numpy as np
import pytest
import trimesh

from aogpu.bench.plate import evaluate_case, plate_case
from aogpu.errors import GridError
from aogpu.mesh import load_mesh
from aogpu.options import BakeOptions
from aogpu.reference import bake as reference_bake
from aogpu.reference import propagate as ref
from aogpu.reference import propagate_visibility as vis
from aogpu.reference.propagate_tensor import _MOMENT, pool_tensor, tensor_facing, tensor_seeds
from aogpu.solid_angle import OCTANT_SR, cell_faces, level_shapes
from aogpu.voxelize import grid_vertices


def _stretched_seeds(res=(12, 9, 7)):
    # A stretched sphere off the origin on a non-cubic grid of non-cubic cells: a swapped axis
    # or face anywhere shows.
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
    sphere.apply_scale((1.0, 0.6, 1.4))
    sphere.apply_translation((0.3, -0.2, 0.1))
    mesh = load_mesh(sphere)
    grid = BakeOptions.resolve(res, propagation="solid-angle").grid(mesh)
    return tensor_seeds(grid, grid_vertices(grid, mesh), mesh.faces), np.asarray(grid.cell_size, float)


@pytest.mark.parametrize("lvl", [0, 1])
def test_the_pairs_are_level_sum_s_without_the_variance(monkeypatch, lvl):
    # On the GPU's receiver grid and with the variance's weight 0, the pairs sum to the landed
    # reference's level, channel by channel: the prototype changes the composition, not the terms.
    monkeypatch.setattr(vis, "VARIANCE_WEIGHT", 0.0)
    seeds, cell = _stretched_seeds()
    shapes = level_shapes(seeds.shape[:3])
    src = vis.second_moment_seeds(seeds)
    if lvl:
        src = vis.pool_second_moments(src)
    top = len(shapes) - 1
    sums = np.zeros((int(np.prod(shapes[0])), 20))
    for pairs in vis.source_pairs(src, lvl, top, cell, shapes[0], 0, "whole"):
        vis._add(sums, *pairs)
    mine = sums.reshape(shapes[0] + (20,))
    theirs = ref.level_sum(seeds if lvl == 0 else pool_tensor(seeds), cell * 2 ** lvl, cell_faces(cell), shapes[0],
                           1 if lvl == 0 else 2, "first" if lvl == 0 else "middle", facing=tensor_facing,
                           moment=_MOMENT)
    assert np.abs(theirs[..., :19]).max() > 0.1
    np.testing.assert_allclose(mine[..., :19], theirs[..., :19], rtol=1e-12, atol=1e-12)


def test_the_pool_carries_the_second_moments():
    # Two unit parts at the centres of two children side by side along x: each lies a quarter
    # of a coarse cell from their common centroid, so the variance along x is 1/16 coarse
    # cells^2, and 0 along y and z.
    seeds = np.zeros((2, 2, 2, 16))
    for x in (0, 1):
        seeds[0, 0, x, 3] = 1.0
        seeds[0, 0, x, _MOMENT] = 0.5
    coarse = vis.pool_second_moments(vis.second_moment_seeds(seeds))[0, 0, 0]
    area = coarse[3]
    centroid = coarse[_MOMENT] / area
    np.testing.assert_allclose(centroid, [0.5, 0.25, 0.25])
    np.testing.assert_allclose(coarse[16:19] / area - centroid ** 2, [1.0 / 16.0, 0.0, 0.0], atol=1e-15)


def test_visibility_hides_inside_the_nearer_cap_only():
    # Nearer zones: a full cap straight up, its front-facing solid angle that of the cap with
    # the same mean resultant (R = 0.9: 4 pi (1 - R)); sources up are hidden, sideways not.
    resultant = 0.9
    cap = 4.0 * np.pi * (1.0 - resultant)
    assert cap / 4.0 < OCTANT_SR  # so the octants' clamp leaves the front solid angle whole
    nearer = np.zeros((3, 20))
    nearer[:, [2, 3, 6, 7]] = cap / 4.0          # the four octants with y > 0
    nearer[:, 16:19] = [0.0, resultant, 0.0]     # D, and the sum of weights 1
    nearer[:, 19] = 1.0
    toward = np.array([[0.0, 1.0, 0.0], [1.0, 0.1, 0.0], [0.0, -1.0, 0.0]])
    np.testing.assert_allclose(vis.visibility(nearer, toward), [0.0, 1.0, 1.0], atol=1e-12)
    half = nearer.copy()
    half[:, 0:8] *= 0.5                          # half the solid angle: a narrower cap, part full
    full = vis.FULL_CAP_WEIGHT * 0.5 + (1.0 - vis.FULL_CAP_WEIGHT)  # its solid angle, in caps
    np.testing.assert_allclose(vis.visibility(half, toward), [1.0 - 0.5 / full, 1.0, 1.0], atol=1e-12)
    assert np.all(vis.visibility(np.zeros((3, 20)), toward) == 1.0)  # nothing nearer
    # Just inside and just outside the cap's edge (cos = 1 - cap / 2 pi = 2R - 1).
    edge = np.arccos(2.0 * resultant - 1.0)
    rim = np.array([[np.sin(a), np.cos(a), 0.0] for a in (edge - 1e-3, edge + 1e-3)])
    np.testing.assert_allclose(vis.visibility(nearer[:2], rim), [0.0, 1.0], atol=1e-12)
    # The same nearer faces with no net direction (D = 0, R = 0): the uniform cap is the whole
    # sphere, so every direction is hidden alike, by the front solid angle over the blended cap.
    round_ = nearer.copy()
    round_[:, 16:19] = 0.0
    whole = vis.FULL_CAP_WEIGHT * cap + (1.0 - vis.FULL_CAP_WEIGHT) * 4.0 * np.pi
    np.testing.assert_allclose(vis.visibility(round_, toward), 1.0 - cap / whole, atol=1e-12)


@pytest.mark.parametrize("composition", ["visibility", "visibility-finer"])
@pytest.mark.parametrize("placement, h", [("above", 0.25), ("above", 0.5), ("tilted", 0.25), ("tilted", 0.5)])
def test_the_plate_s_zones_add(placement, h, composition):
    # One surface seen from one side: its near disk and its rings lie in different zones and
    # directions, so they add. The GPU's bands compose them as independent occluders and miss
    # the truth at h = 0.25 (tests/test_plate.py); the prototype is within the goal's 0.03, at
    # the volume's cells and with levels 2 and up one grid finer than the GPU's. (On the
    # GPU's own receiver grids it misses h = 0.5: BENCHMARKS.md, "Stop 26".)
    case = plate_case(placement, h)
    mesh = (case.vertices, case.faces)
    vol = reference_bake(mesh, 32, bounds=case.bounds, propagation="solid-angle", composition=composition)
    assert abs(evaluate_case(vol, case) - case.truth) < 0.03


def test_on_the_gpu_s_receiver_grids_the_plate_at_h_half_is_missed():
    # What keeps the prototype off the GPU's layout (each level at the cells of the level
    # below, upsampled): h = 0.25 holds, h = 0.5 is 0.037 low at 32^3 (measured; pinned).
    errors = {}
    for h in (0.25, 0.5):
        case = plate_case("above", h)
        vol = reference_bake((case.vertices, case.faces), 32, bounds=case.bounds, propagation="solid-angle",
                             composition="visibility-levels")
        errors[h] = evaluate_case(vol, case) - case.truth
    assert abs(errors[0.25]) < 0.03
    assert errors[0.5] == pytest.approx(-0.037, abs=0.005)


def test_a_plate_behind_another_is_hidden():
    # A second plate at h = 1, straight behind the plate test's at h = 0.25 (on that test's
    # grid): every direction to the far plate passes through the near one, so the truth is the
    # near plate's alone. Summed without visibility the far plate would add its own 0.24; the
    # bands, composing it as an independent occluder, add 0.047 (measured).
    case = plate_case("above", 0.25)
    near = trimesh.Trimesh(case.vertices, case.faces, process=False)
    far = near.copy()
    far.apply_translation((0.0, 0.75, 0.0))
    both = trimesh.util.concatenate([near, far])

    def estimate(mesh, composition):
        vol = reference_bake(mesh, 32, bounds=case.bounds, propagation="solid-angle", composition=composition)
        return evaluate_case(vol, case)

    alone, behind = estimate(near, "visibility"), estimate(both, "visibility")
    assert abs(behind - case.truth) < 0.03
    assert 0.0 <= behind - alone < 0.02
    assert estimate(both, "bands") - estimate(near, "bands") > 0.03


def test_bad_prototype_arguments_fail_cleanly():
    box = trimesh.creation.box()
    with pytest.raises(GridError, match="tensor summary"):
        reference_bake(box, 8, propagation="solid-angle", summary="axes", composition="visibility")
    with pytest.raises(GridError, match="composition must be one of"):
        reference_bake(box, 8, propagation="solid-angle", composition="nearest")
    with pytest.raises(ValueError, match="receivers must be one of"):
        vis.propagate_visibility(np.zeros((4, 4, 4, 16)), np.ones(3), receivers="coarse")
