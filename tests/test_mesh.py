"""Mesh input: every format trimesh reads, arrays, scenes, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from aogpu import MeshError, load_mesh
from conftest import MESH_NAMES, mesh_path


@pytest.mark.parametrize("name", MESH_NAMES)
def test_shared_meshes_load(name):
    m = load_mesh(mesh_path(name))
    assert m.faces.ndim == 2 and m.faces.shape[1] == 3 and len(m.faces) > 1000
    assert m.vertices.dtype == np.float64 and np.all(np.isfinite(m.vertices))
    assert m.name == name


@pytest.mark.parametrize("ext", ["ply", "stl", "off", "glb", "obj"])
def test_formats_round_trip_through_trimesh(tmp_path, ext):
    box = trimesh.creation.box(extents=(1, 2, 3))
    path = tmp_path / f"box.{ext}"
    box.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 12
    np.testing.assert_allclose(m.bounds, box.bounds, atol=1e-6)


def test_scene_is_flattened_with_node_transforms(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box(), transform=trimesh.transformations.translation_matrix([10, 0, 0]))
    scene.add_geometry(trimesh.creation.box(), transform=trimesh.transformations.translation_matrix([-10, 0, 0]))
    path = tmp_path / "two.glb"
    scene.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 24
    np.testing.assert_allclose(m.bounds, [[-10.5, -0.5, -0.5], [10.5, 0.5, 0.5]], atol=1e-6)
    assert len(load_mesh(scene).faces) == 24


def test_arrays_and_trimesh_objects():
    box = trimesh.creation.box()
    assert len(load_mesh(box).faces) == 12
    assert len(load_mesh((box.vertices, box.faces)).faces) == 12
    assert len(load_mesh((box.vertices.tolist(), box.faces.tolist())).faces) == 12


def test_zero_area_triangles_are_dropped_and_counted():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 1, 2]])  # collinear, repeated vertex
    m = load_mesh((v, f))
    assert len(m.faces) == 1 and m.dropped_faces == 2


def test_digest_depends_on_content():
    box = trimesh.creation.box()
    a = load_mesh(box)
    b = load_mesh((box.vertices + 1e-9, box.faces))
    assert a.digest == load_mesh(box).digest != b.digest


@pytest.mark.parametrize("make,pattern", [
    (lambda p: p / "missing.obj", "not found"),
    (lambda p: p, "directory"),
    (lambda p: _write(p / "junk.obj", b"this is not a mesh\n"), "no triangles|not a triangle mesh|cannot load"),
    (lambda p: _write(p / "junk.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\n"), "cannot load"),
    (lambda p: _write(p / "empty.obj", b""), "is empty"),
    (lambda p: _write(p / "points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "no triangles|not a triangle mesh"),
])
def test_bad_files(tmp_path, make, pattern):
    with pytest.raises(MeshError, match=pattern):
        load_mesh(make(tmp_path))


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("verts,faces,pattern", [
    (np.zeros((3, 3)), np.zeros((0, 3), int), "no triangles"),
    ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], "NaN or Inf"),
    ([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]], [[0, 1, 2]], "NaN or Inf"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "outside 0..2"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, -1]], "outside 0..2"),
    ([[0, 0, 0], [1, 0, 0]], [[0, 1, 1]], "zero area"),
    ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], r"shape \(V, 3\)"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], r"shape \(F, 3\)"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1.5]], "integers"),
])
def test_bad_arrays(verts, faces, pattern):
    with pytest.raises(MeshError, match=pattern):
        load_mesh((verts, faces))


def test_unused_nonfinite_vertex_is_harmless():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 0]])
    m = load_mesh((v, [[0, 1, 2]]))
    np.testing.assert_allclose(m.bounds, [[0, 0, 0], [1, 1, 0]])


def test_wrong_type():
    with pytest.raises(MeshError, match="cannot use a int"):
        load_mesh(42)
