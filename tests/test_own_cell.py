"""The own cell's exact solid angle (numpy prototype, :mod:`aogpu.reference.own_cell`):
polygon solid angles and vector solid angles against closed forms, the octant split, and the
prototype composition ``visibility-finer-own``."""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
from aogpu.errors import GridError
from aogpu.grid import Grid
from aogpu.reference import own_cell
from aogpu.solid_angle import OCTANT_SR

from test_plate import square_form_factor


def _square(d: float, side: float = 1.0, facing_origin: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One square (1, 9, 3) of ``side`` centred on the z axis at height d, wound so that its
    normal points toward the origin (-z: a front face) or away."""
    h = side / 2
    corners = np.array([[-h, -h, d], [-h, h, d], [h, h, d], [h, -h, d]])  # clockwise from above: -z
    if not facing_origin:
        corners = corners[::-1]
    poly = np.zeros((1, 9, 3))
    poly[0, :4] = corners
    return poly, np.array([4])


@pytest.mark.parametrize("d", [0.05, 0.25, 0.5, 2.0])
def test_a_square_s_solid_angle_and_direction_integral(d):
    # Solid angle of a square of side 1 at distance d on its axis: 4 arcsin(1 / (1 + 4 d^2)).
    # Its direction integral along the axis is the integral of cos(theta) d(omega), which is pi
    # times the form factor (tests/test_plate.py integrates that one independently).
    poly, count = _square(d)
    omega, vector = own_cell.polygon_solid_angles(poly, count)
    assert omega[0] == pytest.approx(-4.0 * np.arcsin(1.0 / (1.0 + 4.0 * d * d)), rel=1e-12)  # front: < 0
    assert vector[0, 2] == pytest.approx(np.pi * square_form_factor(d), rel=1e-6)
    assert abs(vector[0, 0]) < 1e-12 and abs(vector[0, 1]) < 1e-12
    back, _ = own_cell.polygon_solid_angles(*_square(d, facing_origin=False))
    assert back[0] == pytest.approx(-omega[0], rel=1e-12)


def test_the_octant_parts_sum_to_the_whole(rng):
    # A random triangle around the origin, clipped by the three planes through it: the eight
    # parts' solid angles and direction integrals add up to the whole triangle's.
    for _ in range(20):
        tri = rng.normal(size=(3, 3))
        poly = np.zeros((1, 9, 3))
        poly[0, :3] = tri
        whole, whole_vec = own_cell.polygon_solid_angles(poly, np.array([3]))
        parts, parts_vec = 0.0, np.zeros(3)
        for octant in range(8):
            signs = np.array([1.0 if (octant >> a) & 1 else -1.0 for a in range(3)])
            part, corners = poly, np.array([3])
            for axis in range(3):
                part, corners = own_cell.clip_halfspace(part, corners, np.eye(3)[axis] * signs[axis])
            omega, vec = own_cell.polygon_solid_angles(part, corners)
            parts += omega[0]
            parts_vec += vec[0]
        assert parts == pytest.approx(whole[0], abs=1e-9)
        np.testing.assert_allclose(parts_vec, whole_vec[0], atol=1e-9)


def test_a_plane_through_a_layer_of_cells():
    # The plane z = 1.75 (grid units) crosses the cells of layer 1 a quarter cell above their
    # centres, facing down (-z, toward them). Each of those cells' own part is a unit square at
    # distance 0.25: 4 arcsin(0.8) sr, a quarter of it in each of the four octants with z > 0.
    grid = Grid.make(np.array([[0.0, 0.0, 0.0], [4.0, 4.0, 4.0]]), (4, 4, 4))
    vertices = np.array([[-1.0, -1.0, 1.75], [5.0, -1.0, 1.75], [5.0, 5.0, 1.75], [-1.0, 5.0, 1.75]])
    faces = np.array([[0, 2, 1], [0, 3, 2]])  # wound so the normal is -z
    sums = own_cell.own_cell_sums(grid, vertices, faces).reshape(4, 4, 4, own_cell.SUM_CHANNELS)
    quarter = np.arcsin(0.8)
    layer = sums[1]
    np.testing.assert_allclose(layer[..., 4:8], quarter, rtol=1e-9)   # octants 4-7: z > 0
    np.testing.assert_allclose(layer[..., 0:4], 0.0, atol=1e-12)
    np.testing.assert_allclose(layer[..., 8:16], 0.0, atol=1e-12)     # no back part
    assert np.all(layer[..., 18] > 0) and np.allclose(layer[..., 16:18], 0.0, atol=1e-9)
    np.testing.assert_allclose(layer[..., 19], 2.0 * quarter, rtol=1e-9)
    assert np.abs(np.delete(sums, 1, axis=0)).max() == 0.0  # the other layers hold none of it
    assert quarter <= OCTANT_SR


def test_the_composition_on_the_reference_bake():
    box = aogpu.load_mesh(__import__("trimesh").creation.box((1.0, 0.3, 1.0)))
    plain = aogpu.reference.bake(box, 10, propagation="solid-angle", composition="visibility-finer")
    own = aogpu.reference.bake(box, 10, propagation="solid-angle", composition="visibility-finer-own")
    assert own.settings["composition"] == "visibility-finer-own"
    assert own.data[..., 3].max() <= 1.0 and np.all(np.isfinite(own.data))
    assert (own.data[..., 3] - plain.data[..., 3]).max() > 0.05  # the cells the box's faces cross
    with pytest.raises(GridError, match="propagation='solid-angle'"):
        aogpu.reference.bake(box, 10, composition="visibility-finer-own")
