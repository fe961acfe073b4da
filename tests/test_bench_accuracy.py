"""`aogpu bench accuracy --quick` end to end (CI smoke test), and the ray-cast baseline."""

from __future__ import annotations

import argparse
import csv
import re

import numpy as np
import pytest
import trimesh

# embreex is in the test extra: a missing Embree is a broken install, so these fail rather than skip.

from aogpu.bench.accuracy import PROTOTYPES, errors, goal_check, ground_split, plate_params, run_plate
from aogpu.bench import plate
from aogpu.bench.raycast import bake_raycast, fibonacci_sphere
from aogpu.cli import build_parser, main
from aogpu.mesh import load_mesh


def test_quick_bench_writes_table_csv_and_plot(tmp_path, monkeypatch, shared_meshes, capsys):
    monkeypatch.setenv("AOGPU_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    rc = main(["bench", "accuracy", "--quick", "--no-progress", "--meshes", str(shared_meshes), "-o", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "GL_RENDERER" in printed and "| method |" in printed
    rows = list(csv.DictReader(open(out / "accuracy.csv")))
    methods = {r["method"] for r in rows}
    assert {"willmott", "willmott-xself", "scaled-xself", "raycast-16"} <= methods
    assert {r["mesh"] for r in rows} == {"spot", "plant2"}
    for r in rows:
        for c in ("ground", "surface", "air"):
            assert 0.0 <= float(r[f"{c}_rmse"]) <= 1.0
            assert 0.0 <= float(r[f"{c}_p95"]) <= 1.0
            assert abs(float(r[f"{c}_bias"])) <= float(r[f"{c}_rmse"]) + 1e-9
        assert float(r["time_ms"]) > 0.0
        # The ground's two parts partition its receivers: their squared errors add up to its own.
        share = float(r["ground_under_share"])
        assert 0.0 < share < 0.5
        under, open_ = float(r["ground_under_rmse"]), float(r["ground_open_rmse"])
        assert share * under ** 2 + (1 - share) * open_ ** 2 == pytest.approx(float(r["ground_rmse"]) ** 2, rel=1e-4)
        bias = share * float(r["ground_under_bias"]) + (1 - share) * float(r["ground_open_bias"])
        assert bias == pytest.approx(float(r["ground_bias"]), abs=1e-5)
    assert (out / "accuracy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "accuracy.md").read_text()
    assert "| willmott-xself | 16 |" in report and "### Ground receivers under the model and in the open" in report
    # A cached second run gives the same errors (ground truth is seeded and cached).
    rc = main(["bench", "accuracy", "--quick", "--no-progress", "--no-table", "--meshes", str(shared_meshes),
               "-o", str(out)])
    rows2 = list(csv.DictReader(open(out / "accuracy.csv")))
    assert rc == 0 and [r["surface_rmse"] for r in rows] == [r["surface_rmse"] for r in rows2]


def test_bench_bad_mesh_folder_is_one_line_error(tmp_path, capsys):
    assert main(["bench", "accuracy", "--quick", "--meshes", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mesh folder not found" in err


def test_errors_and_goal_check():
    e = errors(np.array([0.1, 0.2, 0.5]), np.array([0.1, 0.1, 0.1]))
    assert e["bias"] == pytest.approx(0.5 / 3)
    assert e["rmse"] == pytest.approx(np.sqrt((0.01 + 0.16) / 3))
    rows = [{"mesh": "m", "method": a, "resolution": r, "mean_rmse": v, "time_ms": t}
            for a, r, v, t in [("x", 32, 0.05, 1.0), ("raycast-64", 32, 0.06, 300.0), ("x", 64, 0.04, 5.0)]]
    (g,) = goal_check(rows, "x")
    assert g["speedup"] == pytest.approx(300.0) and g["rmse_64"] == 0.04


def test_raycast_bake_sphere():
    # Inside a closed sphere every ray hits (W = 1); far outside a small sphere, W is its solid
    # angle over 4 pi.
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.25)
    m = load_mesh(s)
    bounds = [[-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]]
    vol = bake_raycast(m, 8, rays=1024, bounds=bounds)
    corner = vol.W[0, 0, 0]  # centre (-1.75, -1.75, -1.75), distance 3.03
    d = np.sqrt(3) * 1.75
    expected = 0.5 * (1.0 - np.sqrt(1.0 - (0.25 / d) ** 2))
    assert abs(corner - expected) < 0.003
    assert vol.data.shape == (8, 8, 8, 4) and vol.timings["total"] > 0
    # The stored direction at the corner points toward the sphere (the origin).
    xyz = vol.data[0, 0, 0, :3]
    assert np.dot(xyz / np.linalg.norm(xyz), np.ones(3) / np.sqrt(3)) > 0.95
    inner = bake_raycast(m, 4, rays=256, bounds=[[-0.1] * 3, [0.1] * 3])
    np.testing.assert_array_equal(inner.W, 1.0)
    front = bake_raycast(m, 4, rays=256, bounds=[[-0.1] * 3, [0.1] * 3], front_only=True)
    np.testing.assert_array_equal(front.W, 0.0)  # from inside, every face is a back face


def test_fibonacci_sphere_is_balanced():
    d = fibonacci_sphere(4096)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.abs(d.mean(axis=0)).max() < 1e-3


def test_methods_picks_labels_and_the_numpy_prototype(tmp_path, monkeypatch, shared_meshes, capsys):
    monkeypatch.setenv("AOGPU_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    rc = main(["bench", "accuracy", "--quick", "--no-progress", "--no-plate", "--meshes", str(shared_meshes),
               "--mesh", "spot", "--methods", "willmott,solid-angle-axes@n1", "--methods", "willmott",
               "-o", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "accuracy.csv")))
    assert [r["method"] for r in rows] == ["willmott", "solid-angle-axes@n1"]
    assert rows[1]["family"] == "reference" and rows[1]["device"].startswith("numpy (CPU")
    assert 0.0 < float(rows[1]["mean_rmse"]) < 0.3
    assert main(["bench", "accuracy", "--quick", "--methods", "willmot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown method 'willmot'" in err


def test_plate_rows_bake_a_prototype_on_the_cpu(monkeypatch):
    # Two of the sixteen cases (each is a numpy bake of seconds), no GPU context.
    monkeypatch.setattr(plate, "plate_cases", lambda: [plate.plate_case("above", h) for h in (0.5, 2.0)])
    # Every prototype goes to the numpy reference (a GPU bake would need the context).
    rows = run_plate(None, [16], {m.name: plate_params(m) for m in PROTOTYPES})
    assert [(r["method"], r["height"]) for r in rows] == [(m.name, h) for m in PROTOTYPES for h in (0.5, 2.0)]
    for first, second in zip(rows[::2], rows[1::2]):
        assert first["estimate"] > second["estimate"] > 0.0


def test_plate_phases_move_the_grid_and_report_the_range(monkeypatch, capsys):
    monkeypatch.setattr(plate, "plate_cases", lambda: [plate.plate_case("above", 0.5)])
    seen = []

    class Probe:  # reads back how far the bounds moved, as its "occlusion"
        def __init__(self, bounds):
            self.shift = bounds[0, 0] + 2.0

        def occlusion(self, points, normals):
            return np.array([0.554 + self.shift])

    def bake_fn(vertices, faces, res, bounds, **params):
        seen.append(np.asarray(bounds))
        return Probe(np.asarray(bounds))

    rows = plate.plate_rows(bake_fn, {"probe": {}}, [32], phases=2)
    assert [r["phase"] for r in rows] == [0.0, 0.5]
    case = plate.plate_case("above", 0.5)
    cell = (case.bounds[1] - case.bounds[0]) / 32
    assert np.array_equal(seen[0], case.bounds)
    assert np.allclose(seen[1] - case.bounds, 0.5 * cell * plate.PHASE_DIRECTION)
    md = plate.plate_markdown(rows)
    assert "Error over 2 grid phases" in md
    lo, hi = rows[0]["error"], rows[1]["error"]
    assert f"| probe | 32 | above | {lo:+.3f} … {hi:+.3f} |" in md
    assert md.count("| probe | 32 |") == 2   # the phase-0 table and the range table
    with pytest.raises(ValueError, match="at least 1"):
        plate.plate_rows(bake_fn, {"probe": {}}, [32], phases=0)
    assert main(["bench", "accuracy", "--quick", "--plate-phases", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plate-phases must be at least 1" in err


def test_ground_split_partitions_the_receivers():
    est = np.array([0.5, 0.2, 0.9, 0.0])
    truth = np.array([1.0, 0.2, 1.0, 0.1])
    got = ground_split(est, truth, np.array([True, False, True, False]))
    assert got["ground_under_share"] == 0.5
    assert got["ground_under_rmse"] == pytest.approx(np.sqrt((0.25 + 0.01) / 2))
    assert got["ground_under_bias"] == pytest.approx(-0.3)
    assert got["ground_open_rmse"] == pytest.approx(np.sqrt(0.01 / 2))
    assert got["ground_open_bias"] == pytest.approx(-0.05)
    none = ground_split(est, truth, np.zeros(4, dtype=bool))
    assert none["ground_under_share"] == 0.0 and np.isnan(none["ground_under_rmse"])


def test_the_methods_help_names_every_prototype():
    # The help's list is written out (the CLI does not import the bench to build its parser).
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    bench = next(a for a in sub.choices["bench"]._actions if isinstance(a, argparse._SubParsersAction))
    methods = next(a for a in bench.choices["accuracy"]._actions if "--methods" in a.option_strings)
    words = set(re.findall(r"[\w-]+", methods.help))
    assert {m.name for m in PROTOTYPES} <= words
