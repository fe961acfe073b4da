"""Bad input: every kind gets a typed aogpu exception whose message names the problem and the
fix; on the CLI, one line on stderr and exit code 2; no partial file and no earlier output
damaged."""

from __future__ import annotations

import io
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import trimesh

import aogpu
from aogpu.cli import main
from aogpu.errors import ContextError, GridError, MeshError, OutputError, VolumeFileError

OBJ_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _binary(kind: str) -> bytes:
    mesh = trimesh.creation.icosphere(1)
    blob = mesh.export(file_type=kind)
    return blob.encode() if isinstance(blob, str) else blob


def _truncated(kind: str, fraction: float):
    return lambda: _binary(kind)[: int(len(_binary(kind)) * fraction)]


# (id, file name, bytes or a function making them, message fragment). All raise MeshError.
MESH_FILES = [
    ("empty-file", "m.obj", b"", "empty"),
    ("text-not-a-mesh", "m.obj", b"hello world\nthis is not a mesh\n", "no triangle meshes"),
    ("random-bytes-obj", "m.obj", lambda: np.random.default_rng(1).bytes(3000), "cannot load"),
    ("random-bytes-stl", "m.stl", lambda: np.random.default_rng(2).bytes(3000), "incorrect length"),
    ("random-bytes-ply", "m.ply", lambda: np.random.default_rng(3).bytes(3000), "cannot load"),
    ("unknown-extension", "m.xyz", b"1 2\n", "cannot load"),
    ("png-renamed", "m.obj", b"\x89PNG\r\n\x1a\n" + bytes(64), "m.obj"),
    ("truncated-stl", "m.stl", _truncated("stl", 0.5), "cannot load"),
    ("truncated-ply", "m.ply", _truncated("ply", 0.5), "cannot load"),
    ("truncated-glb", "m.glb", _truncated("glb", 0.5), "cannot load"),
    ("truncated-off", "m.off", _truncated("off", 0.5), "cannot load"),
    ("header-only-stl", "m.stl", _truncated("stl", 0.01), "m.stl"),
    ("no-faces", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "not a triangle mesh"),
    ("nan-vertex", "m.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or Inf"),
    ("inf-vertex", "m.obj", b"v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or Inf"),
    ("index-out-of-range", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "out of bounds"),
    ("negative-index", "m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9\n", "out of bounds"),
    ("zero-area-only", "m.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "zero area"),
]


def _write(tmp_path: Path, name: str, content) -> Path:
    path = tmp_path / name
    path.write_bytes(content() if callable(content) else content)
    return path


def test_mesh_file_kinds_are_distinct():
    assert len({case[0] for case in MESH_FILES}) == len(MESH_FILES)


@pytest.mark.parametrize("case", MESH_FILES, ids=[c[0] for c in MESH_FILES])
def test_bad_mesh_files(tmp_path, case):
    _, name, content, fragment = case
    path = _write(tmp_path, name, content)
    with pytest.raises(MeshError, match=fragment) as info:
        aogpu.load_mesh(path)
    # The message never leaks the charset detector's ImportError.
    assert "charset" not in str(info.value) and "module" not in str(info.value)


def test_missing_and_directory_paths(tmp_path):
    with pytest.raises(MeshError, match="not found"):
        aogpu.load_mesh(tmp_path / "nope.obj")
    with pytest.raises(MeshError, match="directory"):
        aogpu.load_mesh(tmp_path)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file(tmp_path):
    path = _write(tmp_path, "m.obj", OBJ_TRIANGLE.encode())
    path.chmod(0)
    try:
        with pytest.raises(MeshError, match="cannot read"):
            aogpu.load_mesh(path)
    finally:
        path.chmod(0o644)


def test_unreadable_file_via_open_failure(tmp_path, monkeypatch):
    """The permission error path, simulated (the CI user may be root, who reads anything)."""
    import builtins

    path = _write(tmp_path, "m.obj", OBJ_TRIANGLE.encode())
    real_open = builtins.open

    def deny(file, *args, **kw):
        if Path(str(file)) == path:
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kw)

    monkeypatch.setattr(builtins, "open", deny)
    with pytest.raises(MeshError, match="Permission denied"):
        aogpu.load_mesh(path)


V3 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
ARRAY_CASES = [
    ("no-faces", (V3, np.zeros((0, 3), int)), "no triangles"),
    ("faces-not-triangles", (V3, np.array([[0, 1, 2, 0]])), "shape"),
    ("vertices-2d", (V3[:, :2], np.array([[0, 1, 2]])), "shape"),
    ("vertices-strings", (np.array([["a", "b", "c"]] * 3), np.array([[0, 1, 2]])), "not numeric"),
    ("faces-fractional", (V3, np.array([[0.0, 1.0, 1.5]])), "integers"),
    ("faces-out-of-range", (V3, np.array([[0, 1, 3]])), "outside 0..2"),
    ("faces-negative", (V3, np.array([[0, 1, -1]])), "outside 0..2"),
    ("nan-vertices", (np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])), "NaN or Inf"),
    ("inf-vertices", (np.array([[0, 0, 0], [np.inf, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])), "NaN or Inf"),
    ("degenerate", (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]]), np.array([[0, 1, 2]])), "zero area"),
    ("three-items", (V3, np.array([[0, 1, 2]]), None), "pair"),
    ("coordinates-overflow", (V3 * 1e200, np.array([[0, 1, 2]])), "beyond"),
    ("not-a-mesh-object", 42, "cannot use a int"),
]


@pytest.mark.parametrize("case", ARRAY_CASES, ids=[c[0] for c in ARRAY_CASES])
def test_bad_mesh_arrays(case):
    _, source, fragment = case
    with pytest.raises(MeshError, match=fragment):
        aogpu.load_mesh(source)


def test_unused_nan_vertices_are_allowed():
    """A NaN vertex no face uses does not matter: nothing is baked from it."""
    v = np.vstack([V3, [np.nan, np.nan, np.nan]])
    assert len(aogpu.load_mesh((v, np.array([[0, 1, 2]]))).faces) == 1


GRID_CASES = [
    ("resolution-0", dict(resolution=0), "at least 1"),
    ("resolution-negative", dict(resolution=-4), "at least 1"),
    ("resolution-fractional", dict(resolution=7.5), "whole number of cells"),
    ("resolution-fractional-axis", dict(resolution=(8, 7.5, 8)), "whole number"),
    ("resolution-string", dict(resolution="32"), "not the string '32'"),
    ("resolution-bool", dict(resolution=True), "int or"),
    ("resolution-two-values", dict(resolution=(8, 8)), "3 values"),
    ("resolution-axis-zero", dict(resolution=(8, 0, 8)), "on y must be at least 1"),
    ("resolution-above-max", dict(resolution=4096), "above the largest supported"),
    ("above-storage-limit", dict(resolution=(256, 256, 300)), "needs a"),  # device SSBO limit
    ("above-memory-budget", dict(resolution=64, memory_budget="1M"), "memory budget"),
    ("bad-memory-budget", dict(resolution=8, memory_budget="lots"), "memory budget"),
    ("bounds-inverted", dict(bounds=[[1, 0, 0], [0, 1, 1]]), "inverted on x"),
    ("bounds-empty", dict(bounds=[[0, 0, 0], [1, 0, 1]]), "empty on y"),
    ("bounds-nan", dict(bounds=[[0, 0, np.nan], [1, 1, 1]]), "NaN or Inf"),
    ("bounds-shape", dict(bounds=[0, 0, 0, 1, 1, 1]), "shape"),
    ("eps-zero", dict(eps=0.0), "eps must be > 0"),
    ("eps-negative", dict(eps=-0.5), "eps must be > 0"),
    ("eps-nan", dict(eps=float("nan")), "finite"),
    ("eps-inf", dict(eps=float("inf")), "finite"),
    ("combine-unknown", dict(combine="median"), "unknown combine"),
    ("vertex-far-from-grid", dict(bounds=[[0, 0, 0], [1e-9, 1e-9, 1e-9]]), "cells from the grid"),
]


@pytest.mark.parametrize("case", GRID_CASES, ids=[c[0] for c in GRID_CASES])
def test_bad_grid_settings(ctx, case):
    _, kw, fragment = case
    kw = dict(kw)
    res = kw.pop("resolution", 8)
    with pytest.raises(GridError, match=fragment):
        aogpu.bake((V3, np.array([[0, 1, 2]])), res, context=ctx, **kw)


def test_storage_limit_message_says_how_much(ctx):
    with pytest.raises(GridError) as info:
        aogpu.bake((V3, np.array([[0, 1, 2]])), (256, 256, 300), context=ctx)
    msg = str(info.value)
    if 32 * 256 * 256 * 300 <= ctx.max_storage_block_size:
        pytest.skip("this device's storage blocks hold 256x256x300")
    assert "600.0 MiB" in msg and "GL_MAX_SHADER_STORAGE_BLOCK_SIZE" in msg


def test_memory_budget_message_and_environment(ctx, monkeypatch):
    from aogpu.memory import estimate_memory, format_bytes

    need = estimate_memory(64, 3, 1)
    with pytest.raises(GridError) as info:
        aogpu.bake((V3, np.array([[0, 1, 2]])), 64, context=ctx, memory_budget=need.total - 1)
    assert format_bytes(need.total) in str(info.value)
    monkeypatch.setenv("AOGPU_MEMORY_BUDGET", "1M")
    with pytest.raises(GridError, match="memory budget of 1.0 MiB"):
        aogpu.bake((V3, np.array([[0, 1, 2]])), 64, context=ctx)
    monkeypatch.setenv("AOGPU_MEMORY_BUDGET", "64M")
    assert aogpu.bake((V3, np.array([[0, 1, 2]])), 64, context=ctx).resolution == (64, 64, 64)


def test_memory_estimate_counts_the_stage_buffers():
    from aogpu.memory import estimate_memory

    est = estimate_memory((10, 20, 30), n_vertices=100, n_faces=50)
    cells = 6000
    # seeds 32 (and their copy for the sweep, 32) + covered 4 + swept 32 + texture 16 bytes a
    # cell; mesh 12 V + 24 F bytes. The largest storage buffer is the seeds'.
    assert est.device == 116 * cells + 12 * 100 + 24 * 50
    assert est.host == 16 * cells and est.largest_buffer == 32 * cells  # the volume, read into its array
    assert estimate_memory((10, 20, 30), keep_octants=True).host == 80 * cells


def test_device_texture_limit(ctx):
    """A device whose 3D textures are smaller than the resolution (a stand-in context)."""
    from aogpu.bake import check_device
    from aogpu.grid import Grid
    from aogpu.options import BakeOptions

    class Small:
        max_3d_texture_size = 64
        max_storage_block_size = 1 << 30

    with pytest.raises(GridError, match="largest 3D texture \\(64\\)"):
        check_device(BakeOptions(combine="willmott"), Grid.make([[0, 0, 0], [1, 1, 1]], 65), Small())


def test_octant_texture_limit(ctx):
    """The 8 octants of a cell sit side by side along the grid's shortest axis in one 3D
    texture: a device whose textures can't hold 8 of it refuses the bake, saying how to fit."""
    from aogpu.bake import check_device
    from aogpu.gl.octants import octant_layout
    from aogpu.grid import Grid
    from aogpu.options import BakeOptions

    class Small:
        max_3d_texture_size = 64
        max_storage_block_size = 1 << 30

    assert octant_layout((20, 9, 30)).axis == 1 and octant_layout((9, 9, 9)).axis == 2
    check_device(BakeOptions(), Grid.make([[0, 0, 0], [1, 1, 1]], (60, 8, 60)), Small())  # 8 x 8 = 64
    with pytest.raises(GridError, match="along y in a texture 72 texels long.*shortest axis at most 8 cells"):
        check_device(BakeOptions(), Grid.make([[0, 0, 0], [1, 1, 1]], (60, 9, 60)), Small())


def test_released_context():
    c = aogpu.Context()
    c.release()
    with pytest.raises(ContextError, match="released"):
        aogpu.bake((V3, np.array([[0, 1, 2]])), 4, context=c)


def test_unknown_backend(monkeypatch):
    with pytest.raises(ContextError, match="unknown GL backend"):
        aogpu.Context("vulkan")
    monkeypatch.setenv("AOGPU_BACKEND", "metal")
    with pytest.raises(ContextError, match="AOGPU_BACKEND"):
        aogpu.Context()


# -- outputs --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_volume():
    from aogpu import reference

    return reference.bake((V3, np.array([[0, 1, 2]])), (3, 4, 5), keep_octants=True)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_save_to_missing_folder_or_directory(tmp_path, small_volume):
    with pytest.raises(OutputError, match="does not exist"):
        small_volume.save(tmp_path / "missing" / "v.npz")
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(OutputError, match="cannot write"):
        small_volume.save(tmp_path / "d.npz")
    assert _leftovers(tmp_path) == []


def test_failed_write_keeps_the_earlier_file(tmp_path, small_volume, monkeypatch):
    """A writer that dies half-way (disk full) leaves the earlier file intact and no temp file."""
    target = tmp_path / "v.npz"
    small_volume.save(target)
    before = target.read_bytes()

    def half_then_enospc(file, **arrays):
        Path(file).write_bytes(b"PK\x03\x04 partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", half_then_enospc)
    with pytest.raises(OutputError, match="No space left"):
        small_volume.save(target)
    assert target.read_bytes() == before
    assert _leftovers(tmp_path) == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_save_to_read_only_folder(tmp_path, small_volume):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="cannot write"):
            small_volume.save(folder / "v.npz")
    finally:
        folder.chmod(0o755)


# -- volume files ---------------------------------------------------------------------------------
def _npz_bytes(arrays: dict, compressed: bool = True) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def _arrays(vol, **meta_changes) -> dict:
    from aogpu.export.metadata import volume_metadata

    meta = volume_metadata(vol, "rgba32f")  # what AOVolume.save writes
    meta.update(meta_changes)
    meta = {k: v for k, v in meta.items() if v is not _DROP}
    return {"data": vol.data, "octants": vol.octants,
            "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}


_DROP = object()


class Boom:
    """Unpickling this would create a marker file: it proves the loader never unpickles."""

    marker = ""

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _volume_file_cases(vol, tmp_path: Path) -> list[tuple[str, bytes, str]]:
    good = _npz_bytes(_arrays(vol))
    data_nan = vol.data.copy()
    data_nan[0, 0, 0, 1] = np.nan
    data_w = vol.data.copy()
    data_w[0, 0, 0, 3] = 1.5
    long_xyz = vol.data.copy()
    long_xyz[0, 0, 0] = [0.9, 0.0, 0.0, 0.1]
    Boom.marker = str(tmp_path / "UNPICKLED")
    pickled = {"data": np.array([Boom()], dtype=object), "meta": _arrays(vol)["meta"]}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        with zf.open("data.npy", "w") as f:
            np.lib.format.write_array(f, pickled["data"], allow_pickle=True)
        with zf.open("meta.npy", "w") as f:
            np.lib.format.write_array(f, pickled["meta"])
    pickled_bytes = buf.getvalue()
    raw_pickle = pickle.dumps({"data": vol.data})
    zip_other = io.BytesIO()
    with zipfile.ZipFile(zip_other, "w") as zf:
        zf.writestr("readme.txt", "hello")
    return [
        ("empty-file", b"", "not a readable"),
        ("truncated-10", good[:10], "not a readable"),
        ("truncated-half", good[: len(good) // 2], "not a readable"),
        ("truncated-last-byte", good[:-1], "not a readable"),
        ("png", b"\x89PNG\r\n\x1a\n" + bytes(100), "not a readable"),
        ("plain-pickle", raw_pickle, "not a readable"),
        ("npy-not-npz", (lambda b: (np.save(b, vol.data), b.getvalue())[1])(io.BytesIO()), "not a readable"),
        ("other-zip", zip_other.getvalue(), "no 'meta'/'data'"),
        ("other-npz", _npz_bytes({"a": np.zeros(3), "b": np.ones(2)}), "no 'meta'/'data'"),
        ("extra-member", _npz_bytes({**_arrays(vol), "extra": np.zeros(2)}), "unexpected member"),
        ("pickled-object-array", pickled_bytes, "object"),
        ("version-2", _npz_bytes(_arrays(vol, version=2)), "version 2"),
        ("version-string", _npz_bytes(_arrays(vol, version="1")), "version '1'"),
        ("version-true", _npz_bytes(_arrays(vol, version=True)), "version True"),
        ("no-version", _npz_bytes(_arrays(vol, version=_DROP)), "version None"),
        ("format-tag-missing", _npz_bytes(_arrays(vol, format=_DROP)), "format tag"),
        ("meta-not-json", _npz_bytes({**_arrays(vol), "meta": np.frombuffer(b"{not json", np.uint8)}), "not valid JSON"),
        ("meta-not-utf8", _npz_bytes({**_arrays(vol), "meta": np.frombuffer(b"\xff\xfe{}", np.uint8)}), "not valid JSON"),
        ("meta-deeply-nested", _npz_bytes({**_arrays(vol), "meta": np.frombuffer(b"[" * 100000, np.uint8)}), "not valid JSON"),
        ("meta-float-array", _npz_bytes({**_arrays(vol), "meta": np.zeros(4)}), "expected uint8"),
        ("resolution-mismatch", _npz_bytes(_arrays(vol, resolution=[4, 4, 4])), "shape"),
        ("resolution-two-values", _npz_bytes(_arrays(vol, resolution=[3, 4])), "resolution"),
        ("resolution-zero", _npz_bytes(_arrays(vol, resolution=[0, 4, 5])), "resolution"),
        ("resolution-float", _npz_bytes(_arrays(vol, resolution=[3.0, 4, 5])), "resolution"),
        ("resolution-huge", _npz_bytes(_arrays(vol, resolution=[2048, 2048, 2048])), "memory budget"),
        ("bounds-inverted", _npz_bytes(_arrays(vol, bounds=[[1, 1, 1], [0, 0, 0]])), "bounds"),
        ("bounds-missing", _npz_bytes(_arrays(vol, bounds=_DROP)), "bounds"),
        ("data-float64", _npz_bytes({**_arrays(vol), "data": vol.data.astype(np.float64)}), "expected float32"),
        ("data-nan", _npz_bytes({**_arrays(vol), "data": data_nan}), "NaN"),
        ("data-w-above-1", _npz_bytes({**_arrays(vol), "data": data_w}), "range"),
        ("data-xyz-longer-than-w", _npz_bytes({**_arrays(vol), "data": long_xyz}), "range"),
        ("octants-wrong-shape", _npz_bytes({**_arrays(vol), "octants": vol.octants[:4]}), "shape"),
        ("octants-negative", _npz_bytes({**_arrays(vol), "octants": -vol.octants - 1}), "outside"),
        ("settings-not-object", _npz_bytes(_arrays(vol, settings=[1, 2])), "JSON objects"),
        ("npy-header-unbalanced", _raw_npz({"meta.npy": _raw_npy("{'descr': '|u1', 'fortran_order': False, 'shape': (3,"),
                                            "data.npy": _raw_npy("{}")}), "not a readable"),
        ("crc-damaged", _flip_in_member(_npz_bytes(_arrays(vol), compressed=False), "data.npy"), "not a readable"),
    ]


def _raw_npy(header: str, payload: bytes = b"") -> bytes:
    """A .npy version 1.0 file with a hand-written header (found by atheris: an unbalanced
    header made numpy raise tokenize.TokenError, which the loader did not catch)."""
    text = header.encode("latin1")
    text += b" " * (-(len(text) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text + payload


def _raw_npz(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, blob in members.items():
            zf.writestr(name, blob)
    return buf.getvalue()


def _flip_in_member(blob: bytes, member: str) -> bytes:
    """Flip one byte in the middle of a stored (uncompressed) member's data."""
    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        info = zf.getinfo(member)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    pos = start + info.compress_size // 2
    out = bytearray(blob)
    out[pos] ^= 0x5A
    return bytes(out)


VOLUME_CASE_IDS = [
    "empty-file", "truncated-10", "truncated-half", "truncated-last-byte", "png", "plain-pickle",
    "npy-not-npz", "other-zip", "other-npz", "extra-member", "pickled-object-array", "version-2",
    "version-string", "version-true", "no-version", "format-tag-missing", "meta-not-json",
    "meta-not-utf8", "meta-deeply-nested", "meta-float-array", "resolution-mismatch",
    "resolution-two-values", "resolution-zero", "resolution-float", "resolution-huge",
    "bounds-inverted", "bounds-missing", "data-float64", "data-nan", "data-w-above-1",
    "data-xyz-longer-than-w", "octants-wrong-shape", "octants-negative", "settings-not-object",
    "npy-header-unbalanced", "crc-damaged",
]


@pytest.mark.parametrize("case_id", VOLUME_CASE_IDS)
def test_bad_volume_files(tmp_path, small_volume, case_id):
    cases = {c[0]: c for c in _volume_file_cases(small_volume, tmp_path)}
    assert set(cases) == set(VOLUME_CASE_IDS)
    _, blob, fragment = cases[case_id]
    path = tmp_path / "v.npz"
    path.write_bytes(blob)
    with pytest.raises(VolumeFileError, match=fragment):
        aogpu.load(path)
    assert not (tmp_path / "UNPICKLED").exists(), "the loader unpickled something"


def test_good_volume_file_round_trips(tmp_path, small_volume):
    for compressed in (True, False):
        path = tmp_path / f"v{compressed}.npz"
        path.write_bytes(_npz_bytes(_arrays(small_volume), compressed))
        vol = aogpu.load(path)
        assert np.array_equal(vol.data, small_volume.data) and np.array_equal(vol.octants, small_volume.octants)


def test_missing_volume_and_directory(tmp_path):
    with pytest.raises(VolumeFileError, match="not found"):
        aogpu.load(tmp_path / "none.npz")
    with pytest.raises(VolumeFileError, match="not a file"):
        aogpu.load(tmp_path)


# -- the CLI --------------------------------------------------------------------------------------
def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, fragment: str = "") -> None:
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("aogpu: error: "), err
    assert fragment in lines[0], (fragment, lines[0])


@pytest.mark.parametrize("case", MESH_FILES, ids=[c[0] for c in MESH_FILES])
def test_cli_bad_mesh_keeps_earlier_output(tmp_path, capsys, case):
    _, name, content, fragment = case
    path = _write(tmp_path, name, content)
    out = tmp_path / "out.npz"
    out.write_bytes(b"earlier output")
    code, stdout, err = run_cli(capsys, "bake", str(path), "-r", "8", "-o", str(out))
    assert_one_line_error(code, err, fragment)
    assert stdout == ""
    assert out.read_bytes() == b"earlier output"
    assert _leftovers(tmp_path) == []


CLI_ARG_CASES = [
    ("resolution-0", ["-r", "0"], "at least 1"),
    ("resolution-negative", ["-r", "-3"], "at least 1"),
    ("resolution-fractional", ["-r", "1.5"], "resolution must be"),
    ("resolution-words", ["-r", "big"], "resolution must be"),
    ("resolution-two-values", ["-r", "8,8"], "resolution must be"),
    ("resolution-above-max", ["-r", "5000"], "above the largest"),
    ("resolution-above-device", ["-r", "256,256,300"], "GL_MAX_SHADER_STORAGE_BLOCK_SIZE"),
    ("memory-budget", ["-r", "64", "--memory-budget", "2M"], "memory budget"),
    ("memory-budget-words", ["--memory-budget", "lots"], "memory budget"),
    ("eps-zero", ["--eps", "0"], "eps must be > 0"),
    ("eps-negative", ["--eps", "-1"], "eps must be > 0"),
    ("eps-nan", ["--eps", "nan"], "finite"),
    ("eps-words", ["--eps", "x"], "invalid float"),
    ("combine", ["--combine", "median"], "unknown combine"),
    ("out-missing-folder", ["-o", "{tmp}/no/such/v.npz"], "does not exist"),
    ("out-wrong-suffix", ["-o", "{tmp}/v.png"], "no known volume extension"),
    ("out-is-directory", ["-o", "{tmp}/dir.npz"], "cannot write"),
    ("unknown-option", ["--frobnicate"], "unrecognized"),
    ("bad-backend", ["--backend=vulkan"], "invalid choice"),
]


@pytest.mark.parametrize("case", CLI_ARG_CASES, ids=[c[0] for c in CLI_ARG_CASES])
def test_cli_bad_arguments(tmp_path, capsys, case):
    _, args, fragment = case
    mesh = _write(tmp_path, "m.obj", OBJ_TRIANGLE.encode())
    (tmp_path / "dir.npz").mkdir()
    earlier = tmp_path / "earlier.npz"
    earlier.write_bytes(b"earlier output")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    backend = [a for a in args if a.startswith("--backend")]
    rest = [a for a in args if not a.startswith("--backend")]
    try:
        code, stdout, err = run_cli(capsys, *backend, "bake", str(mesh), *rest)
    except SystemExit as exc:  # argparse errors exit through parser.exit
        code, (stdout, err) = exc.code, capsys.readouterr()
    assert_one_line_error(code, err, fragment)
    assert earlier.read_bytes() == b"earlier output"
    assert _leftovers(tmp_path) == []


def test_cli_missing_mesh_and_no_command(tmp_path, capsys):
    code, _, err = run_cli(capsys, "bake", str(tmp_path / "none.obj"))
    assert_one_line_error(code, err, "not found")


def test_cli_in_a_real_process(tmp_path):
    """The installed entry point: exit status 2 and exactly one stderr line."""
    proc = subprocess.run([sys.executable, "-m", "aogpu.cli", "bake", str(tmp_path / "none.obj")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("aogpu: error: mesh file not found")
