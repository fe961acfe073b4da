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
