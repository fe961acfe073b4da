"""Fuzzing with hypothesis: the volume loader and the mesh-to-bake path.

The property is the same everywhere: a generated input either works (and the result is a
valid volume) or raises an ``AogpuError`` subclass; no other exception, no crash, no NaN.
CI runs a fixed set of cases; the ``stress`` twins run ten times more.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from aogpu.export.metadata import volume_metadata

import aogpu
from aogpu import reference
from aogpu.errors import AogpuError, VolumeFileError

from robust_helpers import assert_volume_valid, ci, stress


def _valid_volume() -> aogpu.AOVolume:
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 0.1], [1.0, 1.0, 0.8]])
    return reference.bake((v, np.array([[0, 1, 2], [1, 3, 2]])), (4, 3, 5), keep_octants=True)


VOLUME = _valid_volume()


def _saved_bytes(compressed: bool) -> bytes:
    meta = volume_metadata(VOLUME, "rgba32f")  # what AOVolume.save writes
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(
        buf, data=VOLUME.data, octants=VOLUME.octants,
        meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    return buf.getvalue()


SEEDS = {True: _saved_bytes(True), False: _saved_bytes(False)}


def check_loader(path: Path, blob: bytes) -> str:
    """Load ``blob``; returns 'loaded' or 'rejected'. Anything else fails the test."""
    path.write_bytes(blob)
    try:
        vol = aogpu.load(path)
    except VolumeFileError:
        return "rejected: VolumeFileError"
    assert_volume_valid(vol.data, vol.octants)
    assert vol.data.shape == vol.grid.shape + (4,)
    return "loaded"


@st.composite
def mutated_files(draw):
    """A valid volume file (stored or deflated) with random byte edits, cuts and insertions."""
    blob = bytearray(SEEDS[draw(st.booleans())])
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "set", "cut", "insert", "truncate", "zero-run"]))
        if not blob:
            break
        pos = draw(st.integers(0, len(blob) - 1))
        if op == "flip":
            blob[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "set":
            blob[pos] = draw(st.integers(0, 255))
        elif op == "cut":
            del blob[pos: pos + draw(st.integers(1, 64))]
        elif op == "insert":
            blob[pos:pos] = draw(st.binary(min_size=1, max_size=32))
        elif op == "truncate":
            del blob[pos:]
        else:
            n = draw(st.integers(1, 32))
            blob[pos: pos + n] = bytes(min(n, len(blob) - pos))
    return bytes(blob)


@ci(300)
@given(blob=mutated_files())
def test_fuzz_volume_bytes(tmp_path, blob):
    event(check_loader(tmp_path / "v.npz", blob))


@pytest.mark.stress
@stress(5000)
@given(blob=mutated_files())
def test_fuzz_volume_bytes_stress(tmp_path, blob):
    event(check_loader(tmp_path / "v.npz", blob))


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12,
)


@st.composite
def structured_files(draw):
    """Well-formed archives with fuzzed metadata fields, dtypes and shapes."""
    meta = volume_metadata(VOLUME, "rgba32f")
    for key in draw(st.lists(st.sampled_from(sorted(meta)), max_size=3, unique=True)):
        choice = draw(st.integers(0, 2))
        if choice == 0:
            del meta[key]
        elif choice == 1:
            meta[key] = draw(json_values)
        else:  # plausible but wrong values
            meta[key] = draw(st.sampled_from([[1, 2, 3], [[0, 0, 0], [1, 1, 1]], [0, 0, 0], 2, "1",
                                              [[0, 0, 0], [0, 0, 0]], [2048, 2048, 2048], [-1, 3, 5]]))
    arrays = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
              "data": VOLUME.data, "octants": VOLUME.octants}
    for name in draw(st.lists(st.sampled_from(["data", "octants", "meta"]), max_size=2, unique=True)):
        how = draw(st.sampled_from(["drop", "dtype", "shape", "values"]))
        if how == "drop":
            del arrays[name]
        elif how == "dtype":
            arrays[name] = arrays[name].astype(draw(st.sampled_from(["f2", "f8", "i4", "u1", ">f4", "c8"])))
        elif how == "shape":
            arrays[name] = arrays[name].reshape(-1)[: draw(st.integers(0, arrays[name].size))]
        else:
            arr = arrays[name].copy()
            if arr.size:
                flat = arr.reshape(-1)
                values = ([np.nan, np.inf, -1.0, 2.0, 1e30, 0.0] if arr.dtype.kind in "fc"
                          else [0, 255, ord("{"), ord('"')])
                flat[draw(st.integers(0, flat.size - 1))] = draw(st.sampled_from(values))
            arrays[name] = arr
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@ci(200)
@given(blob=structured_files())
def test_fuzz_volume_structure(tmp_path, blob):
    event(check_loader(tmp_path / "v.npz", blob))


@pytest.mark.stress
@stress(3000)
@given(blob=structured_files())
def test_fuzz_volume_structure_stress(tmp_path, blob):
    event(check_loader(tmp_path / "v.npz", blob))


def test_fuzz_seeds_load():
    """The unmutated fuzz seeds load, so mutations start from a real volume file."""
    for blob in SEEDS.values():
        path = Path(__import__("tempfile").mkdtemp()) / "v.npz"
        assert check_loader(path, blob) == "loaded"


# -- mesh to bake ---------------------------------------------------------------------------------
coordinates = st.one_of(
    st.floats(-10, 10),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 1e-45, 3.4e38, 1e155, float("nan"), float("inf")]),
)


@st.composite
def mesh_arrays(draw):
    """(vertices, faces): mostly plausible meshes, with hostile values mixed in at random."""
    hostile = draw(st.integers(0, 9)) >= 6
    n_v = draw(st.integers(0 if hostile else 3, 9))
    # Plausible coordinates come from numpy (hypothesis favours equal simple floats, which
    # would make most triangles degenerate); hostile draws then overwrite a few of them.
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    vertices = rng.uniform(-10, 10, (n_v, 3)) * draw(st.sampled_from([1.0, 1e-6, 1e6]))
    if hostile and n_v:
        for _ in range(draw(st.integers(1, 4))):
            vertices[draw(st.integers(0, n_v - 1)), draw(st.integers(0, 2))] = draw(coordinates)
    n_f = draw(st.integers(0 if hostile else 1, 8))
    index = st.integers(-2, n_v + 1) if hostile else st.integers(0, max(n_v - 1, 0))
    faces = np.array([[draw(index) for _ in range(3)] for _ in range(n_f)], dtype=np.int64).reshape(n_f, 3)
    return vertices, faces


@st.composite
def bake_settings(draw):
    """(resolution, keyword arguments of aogpu.bake): mostly valid, sometimes not."""
    hostile = draw(st.integers(0, 9)) >= 7
    kw = {}
    res = draw(st.one_of(st.integers(-1 if hostile else 1, 6),
                         st.tuples(st.integers(1, 5), st.integers(1, 5), st.integers(1, 5))))
    if draw(st.booleans()):
        lo = [draw(st.floats(-5, 5)) for _ in range(3)]
        sizes = [0.0, -1.0, 1e-9, 1.0, 3.0, 1e9] if hostile else [1e-3, 1.0, 3.0, 20.0]
        size = [draw(st.sampled_from(sizes)) for _ in range(3)]
        kw["bounds"] = [lo, [a + b for a, b in zip(lo, size)]]
    else:
        kw["eps"] = draw(st.sampled_from([0.5, 0.01, 100.0] + ([0.0, -1.0, float("nan")] if hostile else [])))
    kw["two_sided"] = draw(st.booleans())
    kw["combine"] = draw(st.sampled_from(["willmott", "average", "max"] + (["bogus"] if hostile else [])))
    return res, kw


def check_bake(ctx, mesh, settings) -> str:
    res, kw = settings
    try:
        vol = aogpu.bake(mesh, res, context=ctx, keep_octants=True, **kw)
    except AogpuError as exc:
        return f"rejected: {type(exc).__name__}"
    assert_volume_valid(vol.data, vol.octants)
    return "baked"


@ci(200)
@given(mesh=mesh_arrays(), settings=bake_settings())
def test_fuzz_mesh_arrays_to_bake(ctx, mesh, settings):
    event(check_bake(ctx, mesh, settings))


@pytest.mark.stress
@stress(3000)
@given(mesh=mesh_arrays(), settings=bake_settings())
def test_fuzz_mesh_arrays_to_bake_stress(ctx, mesh, settings):
    event(check_bake(ctx, mesh, settings))


number_tokens = st.one_of(
    st.floats(-5, 5).map(repr), st.integers(-3, 12).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e309", "-0", "0x10", "", "1,5", "+", "."]),
)
obj_lines = st.one_of(
    st.tuples(st.just("v"), number_tokens, number_tokens, number_tokens).map(" ".join),
    st.tuples(st.just("f"), number_tokens, number_tokens, number_tokens).map(" ".join),
    st.tuples(st.just("f"), st.integers(-4, 8).map(str), st.integers(-4, 8).map(str),
              st.integers(-4, 8).map(str), st.integers(-4, 8).map(str)).map(" ".join),
    # Faces that index the base vertices, often valid (quads and negative indices too).
    st.lists(st.sampled_from(["1", "2", "3", "4", "-1", "-2"]), min_size=3, max_size=4).map(lambda t: "f " + " ".join(t)),
    st.lists(st.sampled_from(["1", "2", "3", "4"]), min_size=3, max_size=3).map(lambda t: "f " + " ".join(t)),
    st.sampled_from(["vn 0 0 1", "vt 0.5 0.5", "# comment", "o thing", "g group", "usemtl x",
                     "mtllib missing.mtl", "s off", "f 1/1/1 2/2/2 3/3/3", "f 1//1 2//1 3//1"]),
    st.text(max_size=20).filter(lambda t: "\n" not in t and "\r" not in t),
)


@st.composite
def obj_files(draw):
    base = ["v 0 0 0", "v 1 0 0", "v 0 1 0", "v 0 0 1"]
    lines = base[: draw(st.integers(0, 4))] + draw(st.lists(obj_lines, max_size=12))
    return ("\n".join(lines) + draw(st.sampled_from(["\n", ""]))).encode("utf-8", "surrogatepass")


def check_obj(ctx, path: Path, blob: bytes) -> str:
    path.write_bytes(blob)
    try:
        mesh = aogpu.load_mesh(path)
    except AogpuError as exc:
        return f"rejected: {type(exc).__name__}"
    assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
    return check_bake(ctx, mesh, (4, {}))


@ci(200)
@given(blob=obj_files())
def test_fuzz_obj_files_to_bake(ctx, tmp_path, blob):
    event(check_obj(ctx, tmp_path / "m.obj", blob))


@pytest.mark.stress
@stress(3000)
@given(blob=obj_files())
def test_fuzz_obj_files_to_bake_stress(ctx, tmp_path, blob):
    event(check_obj(ctx, tmp_path / "m.obj", blob))
