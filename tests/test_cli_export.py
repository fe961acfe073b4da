"""``aogpu bake -o OUT.{npz,ktx2,exr,raw}`` and ``aogpu export``: formats, encodings, errors."""

from __future__ import annotations

import re

import numpy as np
import pytest

import aogpu
from conftest import mesh_path
from test_cli import run


def test_bake_to_each_format_and_export_between_them(tmp_path):
    npz = tmp_path / "spot.npz"
    r = run("bake", mesh_path("spot"), "-r", "12", "-o", npz)
    assert r.returncode == 0, r.stderr
    ref = aogpu.load(npz)
    r = run("bake", mesh_path("spot"), "-r", "12", "-o", tmp_path / "spot.ktx2", "--encoding", "rgba8")
    assert r.returncode == 0, r.stderr
    baked8 = aogpu.load(tmp_path / "spot.ktx2")
    np.testing.assert_allclose(baked8.data, ref.data, atol=1 / 255 + 1e-6, rtol=0)
    for out, enc, atol in [("spot.exr", "rgba32f", 0.0), ("spot.raw", None, 1e-3), ("spot16.ktx2", "rgba16f", 1e-3),
                           ("again.npz", None, 0.0)]:
        args = ["export", npz, "-o", tmp_path / out] + (["--encoding", enc] if enc else [])
        r = run(*args)
        assert r.returncode == 0, r.stderr
        assert len(r.stdout.strip().splitlines()) == 1 and "12x" in r.stdout and out in r.stdout
        back = aogpu.load(tmp_path / out)
        np.testing.assert_allclose(back.data, ref.data, atol=atol, rtol=0)
        assert back.settings == ref.settings
    assert (tmp_path / "spot.json").is_file()
    # Export from a non-npz file too (raw via its sidecar), back to lossless npz.
    r = run("export", tmp_path / "spot.json", "-o", tmp_path / "from-raw.npz")
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(aogpu.load(tmp_path / "from-raw.npz").data, aogpu.load(tmp_path / "spot.raw").data)


@pytest.mark.parametrize("args,pattern", [
    (["bake", "{mesh}", "-o", "{tmp}/v.exr", "--encoding", "rgba8"], r"\.exr files hold rgba16f or rgba32f"),
    (["bake", "{mesh}", "-o", "{tmp}/v.npz", "--encoding", "rgba16f"], r"\.npz files hold rgba32f"),
    (["bake", "{mesh}", "-o", "{tmp}/v.ktx2", "--encoding", "bc7"], "invalid choice"),
    (["export", "{tmp}/missing.npz", "-o", "{tmp}/v.ktx2"], "not found"),
    (["export", "{tmp}/notes.ktx2", "-o", "{tmp}/v.npz"], "not a KTX2 file"),
    (["export", "{tmp}/notes.ktx2", "-o", "{tmp}/v.tga"], "no known volume extension"),
    (["export", "{tmp}/notes.ktx2"], "required"),
])
def test_export_errors_are_one_line_and_exit_2(tmp_path, args, pattern):
    notes = tmp_path / "notes.ktx2"
    notes.write_text("not a texture")
    fmt = {"mesh": mesh_path("spot"), "tmp": tmp_path}
    r = run(*[a.format(**fmt) for a in args])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aogpu: error:"), r.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.ktx2"]  # nothing written
