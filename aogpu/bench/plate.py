"""The plate test: a thin square plate above (or beside) one receiver, with analytic truth.

A 1 x 0.02 x 1 box centred at height ``h`` above a receiver at the origin whose normal faces
it; explicit bounds ``[[-2, -0.5, -2], [2, h + 2, 2]]`` (turned with the plate for the x and z
cases). The truth is the plate's form factor seen from the receiver,
``(1/pi) * integral of cos^2(theta) / r^2 dA`` over a unit square at distance ``h`` (the
issue's definition: the plate's mid-plane; its underside at ``h - 0.01`` gives about 0.011 more
at ``h = 0.25``). The ``tilted`` case turns the plate and the receiver's normal by 30 degrees
about x against the grid, which stays axis-aligned: the truth is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..volume import AOVolume

#: Plate heights of the test.
HEIGHTS = (0.25, 0.5, 1.0, 2.0)
#: Placements: above (normal +y), beside along x and along z, and tilted by 30 degrees.
PLACEMENTS = ("above", "beside-x", "beside-z", "tilted")


def plate_form_factor(h: float, samples: int = 1000) -> float:
    """Form factor of a unit square at distance ``h`` seen from its centre axis (midpoint rule)."""
    s = (np.arange(samples) + 0.5) / samples - 0.5
    x, z = np.meshgrid(s, s)
    r2 = x * x + z * z + h * h
    return float((h * h / (r2 * r2)).sum() / (samples * samples) / np.pi)


@dataclass(frozen=True)
class PlateCase:
    placement: str
    height: float
    vertices: np.ndarray   # (V, 3)
    faces: np.ndarray      # (F, 3)
    bounds: np.ndarray     # (2, 3)
    normal: np.ndarray     # (3,) the receiver's, at the origin
    truth: float


def _rotation(axis: int, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def plate_case(placement: str, h: float) -> PlateCase:
    """One case of the plate test."""
    import trimesh

    box = trimesh.creation.box((1.0, 0.02, 1.0))
    v = np.asarray(box.vertices, dtype=np.float64) + np.array([0.0, h, 0.0])
    bounds = np.array([[-2.0, -0.5, -2.0], [2.0, h + 2.0, 2.0]])
    n = np.array([0.0, 1.0, 0.0])
    if placement in ("beside-x", "beside-z"):
        # Swap y with x (or z): the plate stands beside the receiver, its bounds likewise.
        perm = [1, 0, 2] if placement == "beside-x" else [0, 2, 1]
        v, bounds, n = v[:, perm], bounds[:, perm], n[perm]
    elif placement == "tilted":
        r = _rotation(0, 30.0)
        v, n = v @ r.T, r @ n
    elif placement != "above":
        raise ValueError(f"placement must be one of {', '.join(PLACEMENTS)}, not {placement!r}")
    faces = np.asarray(box.faces)
    if placement in ("beside-x", "beside-z"):
        faces = faces[:, ::-1]  # swapping two axes mirrors: keep the normals pointing out
    return PlateCase(placement, h, v, faces, bounds, n, plate_form_factor(h))


def plate_cases() -> list[PlateCase]:
    return [plate_case(p, h) for p in PLACEMENTS for h in HEIGHTS]


def evaluate_case(volume: AOVolume, case: PlateCase) -> float:
    """The volume's AO term at the receiver."""
    return float(volume.occlusion(np.zeros((1, 3)), case.normal[None])[0])


#: The way :func:`plate_rows` shifts the bounds for other grid phases, in cells (not along
#: an axis or a diagonal, so no phase repeats another's alignment on any axis).
PHASE_DIRECTION = np.array([1.0, 0.7, 0.3])


def phase_bounds(bounds: np.ndarray, resolution: int, phase: float) -> np.ndarray:
    """``bounds`` (2, 3) moved by ``phase`` (a fraction of a cell) along :data:`PHASE_DIRECTION`:
    the same case on a grid that lies differently under the receiver."""
    b = np.asarray(bounds, dtype=np.float64)
    return b + phase * (b[1] - b[0]) / resolution * PHASE_DIRECTION


def plate_rows(bake_fn, methods: dict, resolutions, phases: int = 1) -> list[dict]:
    """Rows ``{method, resolution, placement, height, phase, truth, estimate, error}`` for
    every case; ``bake_fn(vertices, faces, resolution, bounds, **params)`` makes the volume.
    ``phases`` > 1 also bakes each case on grids shifted by ``k / phases`` of a cell
    (:func:`phase_bounds`); phase 0 is the test's own grid."""
    if int(phases) < 1:
        raise ValueError(f"phases must be at least 1, not {phases}")
    rows = []
    for name, params in methods.items():
        for res in resolutions:
            for case in plate_cases():
                for k in range(int(phases)):
                    phase = k / int(phases)
                    vol = bake_fn(case.vertices, case.faces, res, phase_bounds(case.bounds, res, phase), **params)
                    est = evaluate_case(vol, case)
                    rows.append({"method": name, "resolution": int(res), "placement": case.placement,
                                 "height": case.height, "phase": phase, "truth": case.truth, "estimate": est,
                                 "error": est - case.truth})
    return rows


def plate_markdown(rows: list[dict]) -> str:
    """One table per placement: estimate (error) per method and resolution, against the truth,
    on the test's grid; with more phases, a last table of the errors' range over them."""
    all_rows, rows = rows, [r for r in rows if r.get("phase", 0.0) == 0.0]
    lines = ["### Plate test (analytic truth; `aogpu.bench.plate`)", ""]
    for placement in dict.fromkeys(r["placement"] for r in rows):
        sel = [r for r in rows if r["placement"] == placement]
        heights = list(dict.fromkeys(r["height"] for r in sel))
        truth = {r["height"]: r["truth"] for r in sel}
        lines += [f"**{placement}**", "", "| method | res | " + " | ".join(f"h = {h:g}" for h in heights) + " | max abs error |",
                  "|---|---:|" + "---:|" * (len(heights) + 1),
                  "| truth | | " + " | ".join(f"{truth[h]:.3f}" for h in heights) + " | |"]
        for key in dict.fromkeys((r["method"], r["resolution"]) for r in sel):
            cells = {r["height"]: r for r in sel if (r["method"], r["resolution"]) == key}
            worst = max(abs(c["error"]) for c in cells.values())
            lines.append(f"| {key[0]} | {key[1]} | " + " | ".join(
                f"{cells[h]['estimate']:.3f} ({cells[h]['error']:+.3f})" for h in heights) + f" | {worst:.3f} |")
        lines.append("")
    if len(rows) < len(all_rows):  # other grid phases too
        n = len({r["phase"] for r in all_rows})
        heights = list(dict.fromkeys(r["height"] for r in all_rows))
        lines += [f"**Error over {n} grid phases** (bounds moved by k/{n} of a cell along "
                  f"{tuple(PHASE_DIRECTION.tolist())}): min … max", "",
                  "| method | res | placement | " + " | ".join(f"h = {h:g}" for h in heights) + " | max abs error |",
                  "|---|---:|---|" + "---:|" * (len(heights) + 1)]
        for key in dict.fromkeys((r["method"], r["resolution"], r["placement"]) for r in all_rows):
            sel = [r for r in all_rows if (r["method"], r["resolution"], r["placement"]) == key]
            spans = []
            for h in heights:
                e = [r["error"] for r in sel if r["height"] == h]
                spans.append(f"{min(e):+.3f} … {max(e):+.3f}")
            worst = max(abs(r["error"]) for r in sel)
            lines.append(f"| {key[0]} | {key[1]} | {key[2]} | " + " | ".join(spans) + f" | {worst:.3f} |")
        lines.append("")
    return "\n".join(lines)
