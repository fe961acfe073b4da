"""Numerical stability of the solid-angle propagation, every composition: random lattice meshes
against the numpy reference, determinism, and meshes of any size.

Properties run twice, as in ``test_stability.py``: a derandomized CI run (fixed cases) and a
long ``stress`` twin (``pytest -m stress``).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import aogpu
from aogpu.solid_angle import COMPOSITIONS, OCTANT_SR

from robust_helpers import assert_volume_valid, ci, lattice_bounds, lattice_soups, resolutions_small, stress
from conftest import mesh_path

#: One source hidden by a whole cap (fullness 1) or not, in one octant: the most a cap edge
#: between float32 and float64 can move W (tests/test_visibility_gpu.py, assert_matches).
ONE_SOURCE_W = OCTANT_SR / (4.0 * np.pi)


def check_bake(ctx, soup, res, two_sided: bool, composition: str) -> None:
    bounds = lattice_bounds(res)
    kwargs = dict(bounds=bounds, two_sided=two_sided, propagation="solid-angle", composition=composition)
    gpu = aogpu.bake(soup, res, context=ctx, **kwargs)
    assert_volume_valid(gpu.data)
    cpu = aogpu.reference.bake(soup, res, **kwargs)
    diff = np.abs(gpu.data - cpu.data).max(axis=-1)
    if composition == "bands":
        # Fixed-point sums (2^-22 a pair) and float32 kernels: measured within 3e-5 on the shared meshes.
        assert diff.max() <= 1e-4, float(diff.max())
    else:
        # As bands but where a source lies on a nearer cap's edge (assert_matches): few texels,
        # never more than one source's octant.
        assert (diff > 1e-4).mean() <= 0.02, np.sort(diff.ravel())[-5:]
        assert diff.max() <= ONE_SOURCE_W, float(diff.max())
    again = aogpu.bake(soup, res, context=ctx, **kwargs)
    assert np.array_equal(again.data, gpu.data), "a second bake of the same input is not bit-identical"


@ci(40)
@given(data=st.data(), res=resolutions_small, two_sided=st.booleans(), composition=st.sampled_from(COMPOSITIONS))
def test_random_mesh_bakes_valid_deterministic_and_match_reference(ctx, data, res, two_sided, composition):
    check_bake(ctx, data.draw(lattice_soups(res)), res, two_sided, composition)


@pytest.mark.stress
@stress(600)
@given(data=st.data(), res=st.tuples(st.integers(1, 24), st.integers(1, 24), st.integers(1, 24)),
       two_sided=st.booleans(), composition=st.sampled_from(COMPOSITIONS))
def test_random_mesh_bakes_stress(ctx, data, res, two_sided, composition):
    check_bake(ctx, data.draw(lattice_soups(res, max_faces=30)), res, two_sided, composition)


@pytest.mark.parametrize("composition", COMPOSITIONS)
@pytest.mark.parametrize("scale", [1e-300, 1e-6, 1e6, 1e140])
def test_any_mesh_size_bakes_the_same_volume(ctx, scale, composition):
    """A solid angle has no unit: scaling the mesh changes only the grid coordinates' float64
    rounding. The kernels work in a power-of-two unit near the cell's size
    (aogpu.solid_angle.kernel_cells); in mesh units a 1e-6 mesh lost 0.005 in W (squared
    projected areas flushed to 0 in float32) and 1e-20 or 1e20 ones up to 1.8. Measured now:
    within 1.4e-6 (bands) and 7.8e-6 (visibility) of the unscaled volume."""
    m = aogpu.load_mesh(mesh_path("spot"))
    moved = aogpu.load_mesh((m.vertices * scale, m.faces))
    a, b = (aogpu.bake(x, 24, context=ctx, propagation="solid-angle", composition=composition) for x in (m, moved))
    assert_volume_valid(b.data)
    assert a.data[..., 3].max() > 0.3
    np.testing.assert_allclose(b.data, a.data, rtol=0, atol=2e-5)
