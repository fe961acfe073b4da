"""Bounds, resolution parsing and the conventions."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from aogpu.errors import GridError
from aogpu.gl.shaders import shader_root
from aogpu.grid import (DIRECTION_EPSILON, OCTANT_SIGNS, Grid, check_bounds, grown_bounds,
                        parse_resolution)


def test_octant_signs_bit_convention():
    for o in range(8):
        for axis in range(3):
            assert OCTANT_SIGNS[o, axis] == (1.0 if o >> axis & 1 else -1.0)
    assert {tuple(s) for s in OCTANT_SIGNS} == {(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)}
    with pytest.raises(ValueError):
        OCTANT_SIGNS[0, 0] = 5.0  # read-only: one definition, nobody edits it


def test_direction_epsilon_matches_glsl():
    text = (shader_root() / "lib" / "conventions.glsl").read_text()
    value = float(re.search(r"#define AO_DIRECTION_EPSILON (\S+)", text).group(1))
    assert value == DIRECTION_EPSILON


@pytest.mark.parametrize("given,expected", [(32, (32, 32, 32)), ((4, 5, 6), (4, 5, 6)),
                                            ([1, 1, 1], (1, 1, 1)), (np.int64(7), (7, 7, 7)),
                                            ((2.0, 3, 4), (2, 3, 4))])
def test_parse_resolution_accepts(given, expected):
    assert parse_resolution(given) == expected


@pytest.mark.parametrize("bad,pattern", [
    (0, "at least 1"), (-3, "at least 1"), (2.5, "whole number"), ((4, 4), "3 values"),
    ((4, 0, 4), "on y must be at least 1"), ("32", "not the string"), ((4, 4.5, 4), "whole number"), (True, "int or"),
    (100000, "above the largest"), (None, "int or"),
])
def test_parse_resolution_rejects(bad, pattern):
    with pytest.raises(GridError, match=pattern):
        parse_resolution(bad)


def test_grown_bounds_follow_malmer():
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([2.0, 3.0, 4.0])
    b = grown_bounds(lo, hi, eps=0.5)
    a = [math.sqrt(3 * 4 / (4 * math.pi * 0.5)), math.sqrt(2 * 4 / (4 * math.pi * 0.5)),
         math.sqrt(2 * 3 / (4 * math.pi * 0.5))]
    np.testing.assert_allclose(b[0], -np.array(a))
    np.testing.assert_allclose(b[1], hi + np.array(a))
    # Smaller eps grows more.
    assert np.all(grown_bounds(lo, hi, eps=0.1)[1] > b[1])


def test_planar_box_still_gets_volume_on_its_flat_axis():
    b = grown_bounds(np.zeros(3), np.array([1.0, 1.0, 0.0]))
    assert b[1, 2] - b[0, 2] > 0
    np.testing.assert_allclose(b[:, :2], [[0, 0], [1, 1]])  # a_x = sqrt(d_y * 0) = 0


@pytest.mark.parametrize("eps", [0, -1, float("nan"), float("inf")])
def test_bad_eps(eps):
    with pytest.raises(GridError, match="eps"):
        grown_bounds(np.zeros(3), np.ones(3), eps)


@pytest.mark.parametrize("bounds,pattern", [
    ([[0, 0, 0], [1, 1, 1], [2, 2, 2]], "shape"), ([[0, 0, 0], [1, 0, 1]], "empty on y"),
    ([[0, 0, 2], [1, 1, 1]], "inverted on z"), ([[0, 0, 0], [1, np.nan, 1]], "NaN"),
])
def test_bad_bounds(bounds, pattern):
    with pytest.raises(GridError, match=pattern):
        check_bounds(bounds)


def test_grid_geometry_and_axis_order():
    g = Grid.make([[0, 0, 0], [4, 2, 1]], (4, 2, 1))
    assert g.shape == (1, 2, 4)
    np.testing.assert_allclose(g.cell_size, [1, 1, 1])
    centers = g.cell_centers()
    assert centers.shape == (1, 2, 4, 3)
    np.testing.assert_allclose(centers[0, 1, 3], [3.5, 1.5, 0.5])  # [z, y, x] -> (x, y, z)
    np.testing.assert_allclose(g.to_grid(np.array([[4.0, 2.0, 1.0]])), [[4, 2, 1]])
