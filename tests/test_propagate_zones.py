"""The solid-angle propagation's levels composed by distance zone (numpy prototype, no GPU):
``composition="zones"`` in :func:`aogpu.reference.propagate.propagate`."""

import numpy as np
import pytest
import trimesh

from aogpu.bench.plate import evaluate_case, plate_case
from aogpu.errors import GridError
from aogpu.grid import Grid
from aogpu.reference import bake as reference_bake
from aogpu.reference import propagate as ref
from aogpu.solid_angle import FADES, FAR, NEAR, band_weight, cell_faces, fade_mask
from aogpu.voxelize import grid_vertices


def test_the_fades_of_adjacent_levels_make_zones():
    # Each band is its two fades, and the outer fade of level l with the inner fade of level
    # l + 1 weigh every source in that zone by one in all: the zones partition distance.
    assert FAR == 2.0 * NEAR
    r = np.linspace(0.0, 100.0, 20001)  # fine cells
    for kind in ("first", "middle", "top"):
        whole = band_weight(r, kind)
        np.testing.assert_array_equal(sum(whole * fade_mask(r, f) for f in FADES), whole)
    for lvl, (low, high) in enumerate([("first", "middle"), ("middle", "middle"), ("middle", "top")]):
        rho = r / 2 ** lvl
        zone = (rho >= NEAR) & (rho < FAR)
        pair = band_weight(rho, low) * fade_mask(rho, "outer") + band_weight(rho / 2, high) * fade_mask(rho / 2, "inner")
        np.testing.assert_allclose(pair[zone], 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="fade must be"):
        fade_mask(r, "middle")


def _seeds(shape=(12, 12, 12), seed=3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    seeds = np.zeros(shape + (12,))
    cells = rng.integers(0, shape[0], size=(25, 3))
    for z, y, x in cells:
        seeds[z, y, x, 0:3] = rng.uniform(0.0, 0.5, 3)
        seeds[z, y, x, 4:7] = rng.uniform(0.0, 0.5, 3)
        seeds[z, y, x, 3] = rng.uniform(0.2, 1.0)
        seeds[z, y, x, 8:11] = seeds[z, y, x, 3] * rng.uniform(0.1, 0.9, 3)
    return seeds


@pytest.mark.parametrize("kind, ratio", [("first", 1), ("middle", 2), ("top", 2)])
def test_a_level_s_fades_add_up_to_its_band(kind, ratio):
    seeds = _seeds()
    src = seeds if ratio == 1 else ref.pool(seeds)
    cell = np.array([0.3, 0.25, 0.2]) * ratio
    face0 = cell_faces(cell / ratio)
    args = (src, cell, face0, seeds.shape[:3], ratio, kind)
    whole = ref.level_sum(*args)
    parts = [ref.level_sum(*args, fade=f) for f in FADES]
    assert all(p.any() for p in parts)
    np.testing.assert_allclose(parts[0] + parts[1], whole, rtol=1e-12, atol=1e-15)


def test_zones_do_not_compose_a_surface_with_itself():
    # A 4^3 grid, a two-level pyramid (its top is level 1, evaluated on the fine grid, so no
    # upsampling blurs the test). One small source 2 cells from the receiver lies in level 0's
    # outer fade (weight 0.74) and level 1's inner fade (0.26) and in no other part. The bands
    # compose those two weighted copies of one surface as two occluders and lose
    # p (1 - p) a^2; the zones add them.
    cell = np.array([0.1, 0.1, 0.1])
    seeds = np.zeros((4, 4, 4, 12))
    source, receiver = (1, 1, 3), (1, 1, 1)   # (z, y, x): centres 2 cells apart along x
    seeds[source + (4,)] = 0.8                # P- on x: the surface faces the receiver
    seeds[source + (3,)] = 0.8                # its area
    seeds[source + (slice(8, 11),)] = 0.8 * 0.5  # centroid at the cell's centre
    face0 = cell_faces(cell)
    p0 = ref.level_sum(seeds, cell, face0, (4, 4, 4), 1, "first")[receiver]
    p1 = ref.level_sum(ref.pool(seeds), 2 * cell, face0, (4, 4, 4), 2, "top")[receiver]
    assert p0[:16].sum() > 0.0 and p1[:16].sum() > 0.0
    zones = ref.propagate(seeds, cell, composition="zones")[receiver]
    bands = ref.propagate(seeds, cell)[receiver]
    np.testing.assert_allclose(bands, ref.compose(p0, p1), rtol=1e-12)
    np.testing.assert_allclose(zones, p0 + p1, rtol=1e-12)
    assert bands[:16].sum() < zones[:16].sum() - 1e-3


def test_zones_bring_the_tensor_s_tilted_plate_into_the_goal():
    # The plate test's tilted case at h = 0.25, 32^3: with the area tensor (the GPU's summary)
    # the bands leave it 0.044 under the truth (the per-axis summary's over-count had hidden the
    # composition's loss); composed by zone it is 0.028 under, within the goal's 0.03 (h = 0.5
    # is not: BENCHMARKS.md, "Stop 25").
    case = plate_case("tilted", 0.25)
    errors = {}
    for composition in ("bands", "zones"):
        vol = reference_bake((case.vertices, case.faces), 32, bounds=case.bounds, propagation="solid-angle",
                             composition=composition)
        errors[composition] = evaluate_case(vol, case) - case.truth
    assert vol.settings["composition"] == "zones"
    assert errors["bands"] < -0.03
    assert abs(errors["zones"]) < 0.03


@pytest.mark.parametrize("kwargs, words", [
    ({"propagation": "solid-angle", "composition": "bogus"}, "composition must be one of"),
    ({"composition": "zones"}, "propagation='solid-angle'"),
])
def test_reference_bake_refuses_a_bad_composition(kwargs, words):
    with pytest.raises(GridError, match=words):
        reference_bake(trimesh.creation.box(), 8, **kwargs)
    with pytest.raises(ValueError, match="composition must be one of"):
        ref.propagate(np.zeros((4, 4, 4, 12)), np.ones(3), composition="bogus")


def test_one_level_pyramids_take_either_composition():
    grid = Grid.make([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]], 2)
    box = trimesh.creation.box((0.5, 0.5, 0.5))
    seeds = ref.area_seeds(grid, grid_vertices(grid, box), np.asarray(box.faces))
    np.testing.assert_array_equal(ref.propagate(seeds, grid.cell_size, composition="zones"),
                                  ref.propagate(seeds, grid.cell_size))
