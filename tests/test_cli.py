"""The command line: one summary line on success, one error line and exit 2 on failure."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import aogpu
from conftest import mesh_path


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "aogpu.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_bake_writes_a_volume_and_one_line(tmp_path):
    out = tmp_path / "plant.npz"
    r = run("bake", mesh_path("plant2"), "-r", "16,20,24", "-o", out)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1
    for word in ("3496 faces", "16x20x24", "upload", "voxelize", "sweep", "encode", "readback", "total", "ms"):
        assert word in lines[0]
    vol = aogpu.load(out)
    assert vol.resolution == (16, 20, 24) and vol.W.max() > 0


def test_info_names_the_renderer():
    r = run("info")
    assert r.returncode == 0, r.stderr
    assert "GL_RENDERER:" in r.stdout and "GL_MAX_3D_TEXTURE_SIZE:" in r.stdout
    assert "GL_MAX_COMPUTE_WORK_GROUP_SIZE:" in r.stdout and "backend:" in r.stdout


def test_demo_writes_a_png(tmp_path):
    r = run("demo", "-o", tmp_path / "demo.png", "-r", "16")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(tmp_path / "demo.png"))
    assert img.ndim == 3 and img.std() > 10  # not blank


@pytest.mark.parametrize("args,pattern", [
    (["bake", "missing.obj"], "not found"),
    (["bake", "{mesh}", "-r", "0"], "at least 1"),
    (["bake", "{mesh}", "-r", "-4"], "at least 1"),
    (["bake", "{mesh}", "-r", "2.5"], "resolution must be"),
    (["bake", "{mesh}", "-r", "4,4"], "resolution must be"),
    (["bake", "{mesh}", "--eps", "0"], "eps must be > 0"),
    (["bake", "{mesh}", "--combine", "nope"], "unknown combine"),
    (["bake", "{mesh}", "-o", "{tmp}/out.txt"], "no known volume extension"),
    (["bake", "{mesh}", "-o", "{tmp}/missing/dir/out.npz"], "does not exist"),
    (["bake", "{junk}"], "cannot load|no triangles"),
    (["bake"], "required"),
    (["frobnicate"], "invalid choice"),
    (["--backend", "vulkan", "info"], "invalid choice"),
])
def test_errors_are_one_line_and_exit_2(tmp_path, args, pattern):
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"solid x\nfacet normal 0 0 1\n")  # truncated ASCII STL
    fmt = {"mesh": mesh_path("spot"), "tmp": tmp_path, "junk": junk}
    r = run(*[a.format(**fmt) for a in args])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aogpu: error:"), r.stderr
    import re
    assert re.search(pattern, lines[0]), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.stl"]  # nothing partial written


def test_failed_bake_keeps_an_earlier_output(tmp_path):
    out = tmp_path / "v.npz"
    assert run("bake", mesh_path("spot"), "-r", "8", "-o", out).returncode == 0
    before = out.read_bytes()
    r = run("bake", tmp_path / "missing.obj", "-o", out)
    assert r.returncode == 2 and out.read_bytes() == before


def test_the_bake_line_names_every_stage_in_order():
    from aogpu import cli
    from aogpu.bake import DISTANCE_STAGE, STAGES

    timings = {name: 0.001 for name in STAGES + (DISTANCE_STAGE,)}
    timings["total"] = 0.01
    names = [part.split()[0] for part in cli._format_timings(timings).split(" | ")[:-1]]
    expected = list(STAGES)
    expected.insert(expected.index("sweep") + 1, DISTANCE_STAGE)  # where the bake runs it
    assert names == expected
