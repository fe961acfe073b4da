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


# Where propagation="solid-angle" misses the goal, measured on llvmpipe (BENCHMARKS.md, plate
# test): every placement at h = 0.25, 0.039-0.047 under the truth. Until stop 25 the
# axis-aligned ones were 0.029 under, within the goal, because the seeds counted the plate's
# side faces twice (they lie on cell planes of this grid, and the clip kept a polygon in the
# plane for both cells); the tilted one, 0.002 under, leaves the goal with the area tensor,
# which no longer over-counts its two-sided cells. Pinned to +-0.01 so a change shows, like
# DEFAULT_REACHED.
SOLID_ANGLE_MISSED = {
    **{(p, 32, 0.25): -0.039 for p in ("above", "beside-x", "beside-z")},
    **{(p, 64, 0.25): -0.041 for p in ("above", "beside-x", "beside-z")},
    ("tilted", 32, 0.25): -0.044,
    ("tilted", 64, 0.25): -0.047,
}


def _solid_angle_error(ctx, res, placement, h):
    case = plate_case(placement, h)
    vol = aogpu.bake((case.vertices, case.faces), res, bounds=case.bounds, context=ctx, propagation="solid-angle")
    return evaluate_case(vol, case) - square_form_factor(h)


def _goal_cases():
    for res in (32, 64):
        for placement in PLACEMENTS:
            for h in HEIGHTS:
                missed = (placement, res, h) in SOLID_ANGLE_MISSED
                marks = [pytest.mark.xfail(strict=True, reason="goal missed: see SOLID_ANGLE_MISSED")] if missed else []
                yield pytest.param(res, placement, h, marks=marks, id=f"{placement}-{res}-h{h:g}")


@pytest.mark.parametrize("res, placement, h", list(_goal_cases()))
def test_solid_angle_plate_within_goal(ctx, res, placement, h):
    # The issue's goal, +-0.03 of the truth (strict xfail where it is missed: a case that
    # starts to pass fails until it leaves SOLID_ANGLE_MISSED). 64^3 joined the default suite
    # once the scatter made its bakes take seconds on llvmpipe (the gather took minutes).
    error = _solid_angle_error(ctx, res, placement, h)
    assert abs(error) <= 0.03, (placement, res, h, round(error, 3))


@pytest.mark.parametrize("key", sorted(SOLID_ANGLE_MISSED))
def test_solid_angle_plate_misses_as_measured(ctx, key):
    placement, res, h = key
    error = _solid_angle_error(ctx, res, placement, h)
    assert abs(error - SOLID_ANGLE_MISSED[key]) <= 0.01, (key, round(error, 3))


@pytest.mark.parametrize("res", [32, 64])
@pytest.mark.parametrize("placement", PLACEMENTS)
def test_visibility_composition_plate_within_goal(ctx, res, placement):
    # composition="visibility-finer" meets the issue's goal in every case, h = 0.25 among them,
    # where the bands miss it (SOLID_ANGLE_MISSED): measured within 0.016 at 32^3 and 0.007 at
    # 64^3 on llvmpipe (BENCHMARKS.md, "Stop 27").
    errors = []
    for h in HEIGHTS:
        case = plate_case(placement, h)
        vol = aogpu.bake((case.vertices, case.faces), res, bounds=case.bounds, context=ctx,
                         propagation="solid-angle", composition="visibility-finer")
        errors.append(evaluate_case(vol, case) - square_form_factor(h))
    assert max(abs(e) for e in errors) <= 0.03, (placement, res, np.round(errors, 3))
