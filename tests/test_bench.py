"""Benchmark commands run end to end (smoke tests: tables printed, nothing timed is asserted)."""

from __future__ import annotations

import subprocess
import sys

from aogpu.bench.stages import format_raycast_table
from conftest import mesh_path


def run(*args):
    return subprocess.run([sys.executable, "-m", "aogpu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


def test_bench_speed_quick(tmp_path):
    out = tmp_path / "speed.md"
    r = run("bench", "speed", mesh_path("spot"), mesh_path("plant2"), "--quick", "--no-progress", "-n", "1",
            "-o", out, "-r", "8", "16", "--processes", "1")
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert text.strip() == r.stdout.strip()
    for heading in ("GL_RENDERER:", "### Stages", "### Sweep layouts", "native C", "### Voxelisation methods",
                    "### Skips", "cold start (no Mesa shader cache)", "### Wall time of aogpu.bake",
                    "| prepared Mesh |", "### Whole processes", "batch: `aogpu bake` of the 2 meshes"):
        assert heading in text, heading
    assert "| plant2 | 3496 | 16³ |" in text


def test_bench_stages(tmp_path):
    r = run("bench", "stages", mesh_path("spot"), "-r", "8", "-n", "2", "--processes", "1",
            "--propagation", "sweep", "solid-angle", "--raycast", "4")
    assert r.returncode == 0, r.stderr
    assert "| spot | 5856 | 8³ |" in r.stdout and "first compilation" in r.stdout
    assert "| spot | 5856 | 8³ | solid-angle |" in r.stdout
    assert "| solid-angle / sweep | raycast-4, ms |" in r.stdout and "| spot | 8³ |" in r.stdout
    assert "| prepare |" in r.stdout and "| prepared Mesh |" in r.stdout and "`aogpu bake spot.obj -r 8" in r.stdout
    assert "| gpu setup | host setup | gpu / host |" in r.stdout and "this device's default: host" in r.stdout


def test_bench_speed_missing_mesh_is_one_line(tmp_path):
    r = run("bench", "speed", tmp_path / "nope.obj")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "not found" in r.stderr


def test_bench_render_through_the_cli():
    r = run("bench", "render", "--size", "160x120", "--runs", "2", "-r", "8")
    assert r.returncode == 0, r.stderr
    assert "GL_RENDERER:" in r.stdout and "AO exact" in r.stdout and "x plain" in r.stdout


def test_raycast_table_columns_line_up_with_or_without_the_sweep():
    for bakes in ({"solid-angle": 10.0}, {"sweep": 5.0, "solid-angle": 10.0}):
        lines = format_raycast_table([{"mesh": "m", "res": 8, "bakes": bakes, "raycast": 100.0}], 4).splitlines()
        assert len({line.count("|") for line in lines}) == 1, lines
    assert "| solid-angle / sweep |" in lines[0] and "| 2.0× |" in lines[2]


def test_bench_passes_names_each_program_and_restores_the_context(ctx):
    import numpy as np

    import aogpu
    from aogpu.bench.passes import profile, timed_passes

    times = profile(mesh_path("spot"), 8, ctx, repeats=2, propagation="solid-angle")
    labels = list(times)
    assert labels[-1] == "bake() call" and all(len(v) == 2 for v in times.values())
    for shader in ("solid_angle_seeds.comp[AO_TWO_SIDED=0,SA_SEED_PASS=1]", "solid_angle_pool.comp"):
        assert shader in labels, labels
    assert any(label.startswith("solid_angle_compose.comp[") and "SA_ENCODE=1" in label for label in labels)
    # The sums per bake are the dispatches' alone: each below the whole call's time.
    assert all(max(times[label]) <= max(times["bake() call"]) for label in labels)
    sink = {}
    with timed_passes(ctx, sink):
        timed = aogpu.bake(mesh_path("spot"), 8, context=ctx, distance=True)
    assert "compute" not in vars(ctx)  # the wrapper is gone: the class's method again
    assert any(label.startswith("distance_refine.comp") for label in sink)
    plain = aogpu.bake(mesh_path("spot"), 8, context=ctx, distance=True)
    np.testing.assert_array_equal(timed.data, plain.data)
    np.testing.assert_array_equal(timed.distance, plain.distance)


def test_bench_passes_through_the_cli():
    r = run("bench", "passes", mesh_path("teapot"), "-r", "8", "-n", "1", "--propagation", "solid-angle")
    assert r.returncode == 0, r.stderr
    assert "GL_RENDERER:" in r.stdout and "### teapot 8³" in r.stdout and "| bake() call |" in r.stdout
    r = run("bench", "passes", mesh_path("teapot"), "-n", "0")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--repeats" in r.stderr
