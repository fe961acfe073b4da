"""The plate test (issue 11): a 1 x 0.02 x 1 plate at height h above, beside (x, z) or tilted
30 degrees against the grid over one receiver, against its analytic form factor.

The truth is integrated here, independently of ``aogpu.bench.plate``: a unit square at
distance h seen from a point on its axis, (1/pi) * integral of cos^2(theta) / r^2 dA.
"""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
from aogpu.bench.plate import HEIGHTS, PLACEMENTS, evaluate_case, plate_case

TRUTH = {0.25: 0.831, 0.5: 0.554, 1.0: 0.239, 2.0: 0.073}  # the issue's numbers, to 3 places


def square_form_factor(h: float, n: int = 600) -> float:
    # Gauss-Legendre in both directions: the integrand is smooth (h > 0).
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = 0.5 * x, 0.5 * w
    X, Z = np.meshgrid(x, x)
    W = np.outer(w, w)
    r2 = X * X + Z * Z + h * h
    return float((W * h * h / (r2 * r2)).sum() / np.pi)


def test_truth_matches_the_issue_and_the_bench():
    for h, t in TRUTH.items():
        assert abs(square_form_factor(h) - t) < 6e-4
        assert abs(plate_case("above", h).truth - square_form_factor(h)) < 1e-5


# What the default sweep (combine="scaled", own seed left out) returns, measured on llvmpipe
# (BENCHMARKS.md, plate test): far too low, and lower at 64^3 than at 32^3. Pinned to +-0.01 so
# a change shows; the goal (+-0.03 of the truth) is reached by propagation="solid-angle" below.
DEFAULT_REACHED = {
    32: {"above": (0.698, 0.401, 0.084, 0.004), "tilted": (0.649, 0.389, 0.178, 0.034)},
    64: {"above": (0.658, 0.255, 0.011, 0.000), "tilted": (0.565, 0.371, 0.119, 0.004)},
}


@pytest.mark.parametrize("res", [32, 64])
@pytest.mark.parametrize("placement", PLACEMENTS)
def test_default_sweep_plate_values(ctx, res, placement):
    reached = DEFAULT_REACHED[res]["tilted" if placement == "tilted" else "above"]
    for h, want in zip(HEIGHTS, reached):
        case = plate_case(placement, h)
        vol = aogpu.bake((case.vertices, case.faces), res, bounds=case.bounds, context=ctx)
        got = evaluate_case(vol, case)
        assert abs(got - want) <= 0.01, (placement, h, got, want)


def _solid_angle_within(ctx, res, placement, tolerance):
    errors = []
    for h in HEIGHTS:
        case = plate_case(placement, h)
        vol = aogpu.bake((case.vertices, case.faces), res, bounds=case.bounds, context=ctx,
                         propagation="solid-angle")
        errors.append(evaluate_case(vol, case) - square_form_factor(h))
    assert max(abs(e) for e in errors) <= tolerance, (placement, np.round(errors, 3))


@pytest.mark.parametrize("res", [32, 64])
@pytest.mark.parametrize("placement", PLACEMENTS)
def test_solid_angle_plate_within_goal(ctx, res, placement):
    # The issue's goal, +-0.03 of the truth. 64^3 joined the default suite once the scatter
    # made its 16 bakes take seconds on llvmpipe (the gather took minutes).
    _solid_angle_within(ctx, res, placement, 0.03)
