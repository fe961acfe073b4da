"""The self-occlusion-free sweep variant: GPU against the numpy reference, and what it means."""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
import aogpu.reference
from aogpu.reference.sweep import sweep as ref_sweep

from conftest import mesh_path


@pytest.mark.parametrize("combine", ["willmott", "average", "max", "blend", "scaled"])
@pytest.mark.parametrize("two_sided", [False, True])
def test_exclude_self_gpu_matches_reference(ctx, combine, two_sided):
    path = mesh_path("teapot")
    g = aogpu.bake(path, (12, 9, 10), combine=combine, two_sided=two_sided, exclude_self=True,
                   keep_octants=True, context=ctx)
    r = aogpu.reference.bake(path, (12, 9, 10), combine=combine, two_sided=two_sided, exclude_self=True,
                             keep_octants=True)
    np.testing.assert_allclose(g.octants, r.octants, atol=2e-6)
    np.testing.assert_allclose(g.data[..., 3], r.data[..., 3], atol=2e-6)
    # The direction of a nearly balanced cell (|D| near 0) is float32 noise on either side;
    # compare it where the octants' sum is clearly non-zero.
    from aogpu.grid import OCTANT_SIGNS

    d = np.linalg.norm(np.einsum("ozyx,oc->zyxc", r.octants.astype(np.float64), OCTANT_SIGNS), axis=-1)
    firm = d > 1e-2
    np.testing.assert_allclose(g.data[firm], r.data[firm], atol=2e-5)
    assert g.settings["exclude_self"] is True


def test_exclude_self_is_combine_of_upstream_full_values(rng):
    # out = C(a', b', c'), a' = seed_a + (1 - seed_a) * out_a: check it cell by cell from the
    # stored outputs and the seeds, on random seeds, for the +x+y+z octant (7).
    seeds = rng.random((8, 5, 6, 7)) * (rng.random((8, 5, 6, 7)) < 0.3)
    out = ref_sweep(seeds, "willmott", exclude_self=True)[7]
    w = seeds[7]
    full = np.pad(w + (1 - w) * out, ((1, 0), (1, 0), (1, 0)))
    a, b, c = full[1:, 1:, :-1], full[1:, :-1, 1:], full[:-1, 1:, 1:]
    np.testing.assert_allclose(out, (a + b + c - a * b * c) / 3.0, atol=1e-12)
    # And the kept-in sweep's value is exactly w + (1 - w) * out.
    np.testing.assert_allclose(ref_sweep(seeds, "willmott", exclude_self=False)[7], w + (1 - w) * out, atol=1e-12)


def test_exclude_self_drops_own_seed_only():
    # A single seeded cell sees nothing of itself when its own seed is left out.
    seeds = np.zeros((8, 4, 4, 4))
    seeds[:, 1, 1, 1] = 0.5
    kept = ref_sweep(seeds, "average", exclude_self=False)
    left = ref_sweep(seeds, "average", exclude_self=True)
    assert np.all(kept[:, 1, 1, 1] == 0.5)
    assert np.all(left[:, 1, 1, 1] == 0.0)
    assert left.max() > 0.0  # downstream cells still see it


def test_default_is_blend_without_own_seed_and_willmott_stays_selectable(ctx):
    from aogpu.grid import DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF

    assert (DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF) == ("scaled", True)
    path = mesh_path("spot")
    default = aogpu.bake(path, 10, keep_octants=True, context=ctx)
    assert default.settings["combine"] == "scaled" and default.settings["exclude_self"] is True
    published = aogpu.bake(path, 10, combine="willmott", exclude_self=False, keep_octants=True, context=ctx)
    ref = aogpu.reference.bake(path, 10, combine="willmott", exclude_self=False, keep_octants=True)
    np.testing.assert_allclose(published.octants, ref.octants, atol=2e-6)
    assert np.abs(default.octants - published.octants).max() > 1e-3


def test_blend_lies_between_average_and_willmott(rng):
    from aogpu.reference.sweep import COMBINE_FUNCTIONS

    a, b, c = rng.random((3, 1000))
    blend = COMBINE_FUNCTIONS["blend"](a, b, c)
    assert np.all(COMBINE_FUNCTIONS["willmott"](a, b, c) <= blend + 1e-15)
    assert np.all(blend <= COMBINE_FUNCTIONS["average"](a, b, c) + 1e-15)
    np.testing.assert_allclose(blend, (a + b + c - a * b * c / 4) / 3)


def test_scaled_combine_lambda_follows_cell_size():
    from aogpu.grid import combine_lambda
    from aogpu.reference.sweep import sweep as ref

    assert combine_lambda(8) == 1.0 and combine_lambda(16) == 1.0
    assert combine_lambda(32) == pytest.approx(0.5) and combine_lambda(64) == pytest.approx(0.25)
    assert combine_lambda((16, 64, 256)) == pytest.approx(16 / 64)  # geometric mean 64
    # At 16 cells it is Willmott's recurrence exactly; at 32 it decays less behind a wall.
    seeds = np.zeros((8, 16, 16, 16))
    seeds[:, :, :, 0] = 1.0
    np.testing.assert_allclose(ref(seeds, "scaled", False), ref(seeds, "willmott", False))
    seeds32 = np.zeros((8, 32, 32, 32))
    seeds32[:, :, :, 0] = 1.0
    s, w = ref(seeds32, "scaled", False), ref(seeds32, "willmott", False)
    assert np.all(s[7, :, :, 8] >= w[7, :, :, 8]) and s[7, 16, 16, 8] > w[7, 16, 16, 8] + 0.05


def test_scaled_gpu_at_non_cubic_resolution(ctx):
    path = mesh_path("plant2")
    g = aogpu.bake(path, (40, 24, 36), keep_octants=True, context=ctx)
    r = aogpu.reference.bake(path, (40, 24, 36), keep_octants=True)
    assert g.settings["combine"] == "scaled"
    np.testing.assert_allclose(g.octants, r.octants, atol=3e-6)
