"""Speed work changes no result: every way into a bake gives the same volume, bit for bit.

Paths: a file path, a trimesh.Trimesh (first and second time), a prepared Mesh (fresh and
with its kept upload), (vertices, faces) arrays, and a batch. Also the fast OBJ reader
against trimesh, the sort-free validation against a np.unique reference, the prepare
stage and wall-clock total, and the batch command line.
"""

from __future__ import annotations

import gc
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import aogpu
from aogpu.batch import bake_many, expand_inputs
from aogpu.cli import main
from aogpu.gl.context import MAX_KEPT
from aogpu.mesh import DEGENERATE_AREA_FRACTION, _validate, triangle_cross
from aogpu.objfast import read_plain_obj
from conftest import MESH_NAMES, mesh_path

def _same(a: aogpu.AOVolume, b: aogpu.AOVolume, name: bool = True, layout: bool = True) -> None:
    """Same data, bounds and settings (timings differ run to run). ``name=False``: a Trimesh
    or arrays carry no file name, so ``settings["mesh"]`` differs and nothing else may.
    ``layout=False``: the same triangles on other vertex arrays (trimesh splits a textured
    OBJ's vertices at seams, the fast reader does not), so the arrays' digest differs too."""
    assert a.data.dtype == b.data.dtype and np.array_equal(a.data, b.data)
    assert np.array_equal(a.bounds, b.bounds)
    drop = (() if name else ("mesh",)) + (() if layout else ("mesh_sha256",))
    assert {k: v for k, v in a.settings.items() if k not in drop} == \
        {k: v for k, v in b.settings.items() if k not in drop}


@pytest.mark.parametrize("name", ["teapot", "spot"])  # a plain OBJ and one with texture coordinates
def test_every_path_bakes_the_same_volume(ctx, tmp_path, name):
    path = mesh_path(name)
    by_path = aogpu.bake(path, 16, context=ctx)
    tm = trimesh.load(path, process=False)
    by_trimesh = [aogpu.bake(tm, 16, context=ctx) for _ in range(2)]  # second: recognised, upload kept
    prepared = aogpu.prepare(path)
    by_mesh = [aogpu.bake(prepared, 16, context=ctx) for _ in range(2)]
    by_arrays = aogpu.bake((tm.vertices, tm.faces), 16, context=ctx)
    batch = [r.volume for r in bake_many([path, path], 16, context=ctx)]
    for v in by_mesh + batch:
        _same(by_path, v)
    for v in by_trimesh + [by_arrays]:
        assert v.settings["mesh"] == "mesh" and by_path.settings["mesh"] == name
        _same(by_path, v, name=False, layout=name != "spot")


def test_kept_upload_matches_a_fresh_one_at_each_grid(ctx):
    mesh = aogpu.prepare(mesh_path("fandisk"))
    for method in ("columns", "raster"):
        fresh = {r: aogpu.bake(mesh_path("fandisk"), r, context=ctx, voxelize_method=method) for r in (8, (12, 16, 20))}
        for r in (8, (12, 16, 20), 8):  # back to 8: the kept upload of that grid
            _same(fresh[r], aogpu.bake(mesh, r, context=ctx, voxelize_method=method))


@pytest.mark.parametrize("name", ["stanford-bunny", "teapot"])
def test_pair_index_and_binary_search_voxelise_alike(ctx, monkeypatch, name):
    import aogpu.voxelize as vox

    mesh = aogpu.load_mesh(mesh_path(name))
    arrays = (mesh.vertices, mesh.faces)
    for res in (8, (24, 40, 16)):
        indexed = aogpu.bake(arrays, res, context=ctx, keep_octants=True)
        with monkeypatch.context() as m:
            m.setattr(vox, "MAX_INDEXED_PAIRS", 0)  # every pair searches its triangle
            searched = aogpu.bake(arrays, res, context=ctx, keep_octants=True)
        _same(indexed, searched)
        assert np.array_equal(indexed.octants, searched.octants)


def test_encode_to_buffer_matches_the_texture_encode(ctx, rng):
    """The bake's encode (into a buffer, read back) and LiveBake's (into the texture) store the
    same bits, on random swept values including nearly solid cells and exact ties."""
    from aogpu.encode import encode, encode_to_buffer, read_volume
    from aogpu.gl.octants import upload_octants
    from aogpu.grid import Grid

    for res in ((5, 7, 3), (16, 16, 16), (33, 2, 17)):
        grid = Grid.make([[0, 0, 0], [1, 1, 1]], res)
        swept = rng.uniform(0, 1, (8,) + grid.shape).astype(np.float32)
        swept[:, 0] = 0.5  # all octants equal: D = 0
        swept[:, -1] = 1.0 - rng.uniform(0, 1e-6, swept[:, -1].shape).astype(np.float32)
        buf = upload_octants(ctx, grid.resolution, swept)
        tex, texels = encode(ctx, grid, buf), encode_to_buffer(ctx, grid, buf)
        try:
            assert read_volume(grid, tex).tobytes() == read_volume(grid, texels).tobytes()
        finally:
            for obj in (buf, tex, texels):
                obj.release()


def test_kept_uploads_die_with_their_mesh(monkeypatch):
    import aogpu.gl.context as context_module

    with aogpu.Context() as c:
        meshes = [aogpu.load_mesh(trimesh.creation.icosphere(subdivisions=1, radius=1 + i)) for i in range(3)]
        for m in meshes:
            aogpu.bake(m, 8, context=c)
        assert len(c._kept) == 3
        del m, meshes
        gc.collect()  # a Trimesh sits in reference cycles; its Mesh lives until the Trimesh goes
        aogpu.bake(aogpu.prepare(trimesh.creation.box()), 8, context=c)  # the next keep drops dead owners
        assert len(c._kept) == 1
        alive = [aogpu.prepare(trimesh.creation.box()) for _ in range(MAX_KEPT + 2)]
        for m in alive:  # never more than MAX_KEPT, the oldest go first
            aogpu.bake(m, 8, context=c)
        assert [ref() for ref, _ in c._kept.values()] == alive[-MAX_KEPT:]
        assert all(upload.nbytes == 12 * (64 + 4) + 4 + 4 * upload.n_pairs for _, upload in c._kept.values())  # a box
        monkeypatch.setattr(context_module, "MAX_KEPT_BYTES", 2 * next(iter(c._kept.values()))[1].nbytes)
        aogpu.bake(alive[0], 8, context=c)  # over the byte cap: the oldest go
        assert [ref() for ref, _ in c._kept.values()] == [alive[-1], alive[0]]
    assert not c._kept


def test_trimesh_is_prepared_once_and_again_after_an_edit(ctx):
    tm = trimesh.load(mesh_path("teapot"), process=False)
    first = aogpu.prepare(tm)
    assert aogpu.prepare(tm) is first  # unchanged: the same Mesh, not validated again
    tm.vertices[0] += 0.25  # a tracked in-place edit
    edited = aogpu.prepare(tm)
    assert edited is not first and edited.digest != first.digest
    assert np.array_equal(edited.vertices, tm.vertices)
    _same(aogpu.bake(tm, 16, context=ctx), aogpu.bake((np.array(tm.vertices), np.array(tm.faces)), 16, context=ctx))
    other = trimesh.load(mesh_path("teapot"), process=False)
    assert aogpu.prepare(other).digest == first.digest  # same content, same digest (and cache key)


def test_prepared_mesh_arrays_are_read_only_copies():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    m = aogpu.prepare((v, [[0, 1, 2]]))
    v[0, 0] = 5.0  # the caller's array is not the mesh's
    assert m.vertices[0, 0] == 0.0 and not m.vertices.flags.writeable and not m.faces.flags.writeable


def test_timings_have_prepare_and_a_wall_clock_total(ctx):
    import time

    start = time.perf_counter()
    v = aogpu.bake(mesh_path("teapot"), 16, context=ctx)
    wall = time.perf_counter() - start
    stages = ("prepare", "upload", "voxelize", "sweep", "encode", "readback")
    assert set(stages) <= set(v.timings)
    assert sum(v.timings[s] for s in stages) <= v.timings["total"] <= wall


# -- validation ---------------------------------------------------------------------------

def _validate_with_unique(vertices, faces):
    """The validation as it was, with np.unique: what the sort-free one must reproduce."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces).astype(np.int64)
    used = v[np.unique(f)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    side = float((hi - lo).max())
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = (v - lo) / side
    a, b, c = (scaled[f[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area2 = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    keep = area2 > 2.0 * DEGENERATE_AREA_FRACTION * float(np.sum(((hi - lo) / side) ** 2))
    kept = v[np.unique(f[keep])]
    return f[keep], cross[keep] / area2[keep, None], np.stack([kept.min(axis=0), kept.max(axis=0)]), int((~keep).sum())


def test_sort_free_validation_matches_the_unique_one(rng):
    v = rng.normal(size=(400, 3)) * [1.0, 3.0, 0.5]
    v[7] = np.nan  # unused below
    f = rng.integers(0, 400, size=(900, 3))
    f = f[(f != 7).all(axis=1)]
    f[:20, 2] = f[:20, 1]  # zero-area faces
    f[20:25] = [3, 5, 3]
    faces, normals, box, dropped = _validate_with_unique(v, f)
    m = _validate(v, f, "random")
    assert np.array_equal(m.faces, faces) and m.dropped_faces == dropped >= 25
    assert np.array_equal(m.box, box) and np.array_equal(m.bounds, box)
    np.testing.assert_allclose(m.normals, normals, rtol=0, atol=1e-15)  # np.cross rounds alike, not always bitwise
    # The written-out cross product is the one the bake used before this change.
    s = (np.asarray(v) - v[np.unique(f)].min(axis=0)) / float(np.ptp(v[np.unique(f)], axis=0).max())
    a, b, c = (s[f[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    expected = np.stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                         e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]], axis=1)
    with np.errstate(invalid="ignore"):
        assert np.array_equal(triangle_cross(s, f), expected, equal_nan=True)


# -- the fast OBJ reader --------------------------------------------------------------------

@pytest.mark.parametrize("name", MESH_NAMES)
def test_fast_obj_reader_matches_trimesh_or_declines(name):
    path = mesh_path(name)
    fast = read_plain_obj(path.read_bytes())
    tm = trimesh.load(path, process=False)
    assert fast is not None
    assert fast[0].dtype == tm.vertices.dtype and fast[1].dtype == tm.faces.dtype
    by_path, by_trimesh = aogpu.load_mesh(path), aogpu.load_mesh(tm)
    assert by_path.albedo is None and by_trimesh.albedo is None  # no colours in these files
    if name in ("spot", "plant2"):  # texture coordinates: trimesh may split vertices at seams
        assert len(fast[0]) <= len(tm.vertices)
        assert np.array_equal(fast[0][fast[1]], tm.vertices[tm.faces])  # the same triangles in order
        return
    assert np.array_equal(fast[0], tm.vertices) and np.array_equal(fast[1], tm.faces)
    assert by_path.digest == by_trimesh.digest


@pytest.mark.parametrize("name", ["spot", "plant2"])  # texture coordinates; plant2 also normals, a material
def test_a_textured_obj_bakes_as_trimesh_loads_it(ctx, name):
    """The fast reader's unsplit vertices make the same triangles, so both propagations'
    volumes are bit-identical to those of trimesh's mesh, and the albedo is the same."""
    path = mesh_path(name)
    tm = trimesh.load(path, process=False)
    assert aogpu.load_mesh(path).albedo == aogpu.load_mesh(tm).albedo
    for propagation in ("sweep", "solid-angle"):
        a = aogpu.bake(path, 16, propagation=propagation, context=ctx)
        b = aogpu.bake(tm, 16, propagation=propagation, context=ctx)
        assert np.array_equal(a.data, b.data) and np.array_equal(a.bounds, b.bounds)


@pytest.mark.parametrize("name", ["sub/m.mtl", "/m.mtl", "x" * 300 + ".mtl"])
def test_a_material_library_is_found_as_trimesh_finds_it(tmp_path, name):
    """trimesh's resolver also tries the name without a leading slash and the bare file name;
    a name the file system cannot look up (too long) is left to trimesh, not an error."""
    (tmp_path / "m.mtl").write_bytes(b"newmtl red\nKd 0.8 0.1 0.1\n")
    path = tmp_path / "t.obj"
    path.write_bytes(TRIANGLE_WITH_MATERIAL.replace(b"m.mtl", name.encode()))
    by_path = aogpu.load_mesh(path)
    assert by_path.albedo == aogpu.load_mesh(trimesh.load(path, process=False)).albedo
    assert (by_path.albedo is None) == name.startswith("x")


TRIANGLE_WITH_MATERIAL = b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl red\nf 1/1 2/2 3/3\n"


@pytest.mark.parametrize("library", [None, b"newmtl red\nKd 0.9 0.1 0.1\n", b"newmtl red\nKd 1 1 1\nmap_Kd red.png\n"])
def test_an_obj_with_a_material_has_trimesh_s_albedo(tmp_path, library):
    """A missing material library leaves the mesh without colours, in trimesh too; one that
    exists is read by trimesh: its Kd (a reflectance, linear) or its texture's mean colour."""
    from PIL import Image

    path = tmp_path / "m.obj"
    path.write_bytes(TRIANGLE_WITH_MATERIAL)
    if library is not None:
        (tmp_path / "m.mtl").write_bytes(library)
        Image.new("RGB", (2, 2), (230, 20, 20)).save(tmp_path / "red.png")
    assert read_plain_obj(TRIANGLE_WITH_MATERIAL) is not None
    by_path, by_trimesh = aogpu.load_mesh(path), aogpu.load_mesh(trimesh.load(path, process=False))
    assert by_path.albedo == by_trimesh.albedo
    if library is None:
        assert by_path.albedo is None
    elif b"map_Kd" in library:
        assert by_path.albedo is not None and by_path.albedo[0] > by_path.albedo[1]  # the red texture
    else:
        np.testing.assert_allclose(by_path.albedo, (230 / 255, 26 / 255, 26 / 255))  # Kd in trimesh's 8 bits
    assert np.array_equal(by_path.vertices[by_path.faces], by_trimesh.vertices[by_trimesh.faces])


PLAIN = [
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"# header\n\n#\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\n\n# faces\nf 1 2 3\nf 2 3 1\n# end\n",  # unused vertex 4
    b"v 1e-06 -2.5E+3 .5\r\nv 1.0 0 0\r\nv 0 1 0\r\nv 9 9 9\r\nf 4 2 3\r\nf 1 2 4\r\n",  # CRLF, exponents
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3",  # no final newline
    b"# re-exported, e+e\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # -e / +e outside the vertex data
]
WITH_UV_OR_NORMALS = [
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",
    # vt and vn before the v lines; vertex 2 has two texture coordinates (a seam trimesh splits)
    b"# x\nvt 0 0\nvt 1 0\nvn 0 0 1\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n\nf 1/1/1 2/2/1 3/1/1\nf 2/1/1 4/1/1 3/2/1\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 9 9 9\nvt 0.5 1e-3\nvt 1 1 0\nf 4/2 2/1 3/1\n",  # unused vertex 1
    b"v 0 0 0\nvt 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n",  # v lines not together
    # each vertex's v, vn and vt lines together, as plant2's, and a material
    b"# x\nv 0 0 0\nvn 0 0 1\nvt 0 0\nv 1 0 0\nvn 0 0 1\nvt 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 1\n"
    b"mtllib none.mtl\nusemtl a\nf 1/1/1 2/2/2 3/3/3\n",
]


def _read_both(tmp_path, data: bytes):
    """The fast reader's arrays (which must be there) and trimesh's mesh of the same file."""
    path = tmp_path / "m.obj"
    path.write_bytes(data)
    fast = read_plain_obj(data)
    assert fast is not None
    return fast, trimesh.load(path, process=False), path


@pytest.mark.parametrize("data", WITH_UV_OR_NORMALS)
def test_fast_obj_reader_keeps_the_triangles_of_files_with_uvs_or_normals(tmp_path, data):
    fast, tm, _ = _read_both(tmp_path, data)
    assert np.array_equal(fast[0][fast[1]], tm.vertices[tm.faces])
    assert len(fast[0]) <= len(tm.vertices) and fast[1].max() == len(fast[0]) - 1  # unused ones dropped


NOT_PLAIN = [
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3 4\n",  # a quad
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",  # negative indices
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2 3\n",  # corners of mixed forms
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/2 2/1 3/1\n",  # a texture index out of range
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/ 2/ 3/\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/ 2/1/ 3/1/\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn n a n\nf 1//1 2//1 3//1\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 1-2 4\nf 1/1 2/1 3/1\n",  # not numbers, though made of number bytes:
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 1.2.3 4\nf 1/1 2/1 3/1\n",  # trimesh refuses these files
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0  1\nf 1/1 2/1 3/1\n",
    b"o thing\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nf 1 2 4\n",  # interleaved
    b"v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n",  # w coordinate
    b"v 0 0 0\nv 1 0\nv 0 1 0 0\nf 1 2 3\n",  # 9 values, wrong per line
    b"v 0\t0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # a tab
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 # c\n",
    b"# mtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\nusemtl b\nf 3 2 1\n",  # trimesh groups by material
    b"v 0 0 0\nv 1 0 0\nusemtl a\nv 0 1 0\nf 1 2 3\n",  # a material line among the vertices
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nusemtl a\n",  # after the faces
    b"mtllib a.mtl\nmtllib b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",  # out of range: trimesh's error
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 1.2.3 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # not a number, though made of number bytes
    b"v - 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 1-e5 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # trimesh rewrites -e in the vertex data
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 1+e2 0\nf 1/1 2/1 3/1\n",
]


@pytest.mark.parametrize("data", PLAIN)
def test_fast_obj_reader_on_plain_files(tmp_path, data):
    fast, tm, path = _read_both(tmp_path, data)
    assert np.array_equal(fast[0], tm.vertices) and np.array_equal(fast[1], tm.faces)
    assert aogpu.load_mesh(path).digest == aogpu.load_mesh(tm).digest


@pytest.mark.parametrize("data", NOT_PLAIN)
def test_fast_obj_reader_declines_the_rest(data):
    assert read_plain_obj(data) is None


@pytest.mark.parametrize("name", ["teapot", "spot", "plant2"])  # texture coordinates; normals, a material
def test_bake_of_a_plain_obj_does_not_import_trimesh(tmp_path, name):
    code = ("import sys; from aogpu.cli import main; "
            f"rc = main(['bake', {str(mesh_path(name))!r}, '-r', '8', '-o', {str(tmp_path / 't.npz')!r}]); "
            "print(rc, 'trimesh' in sys.modules, 'PIL' in sys.modules, 'aogpu.viewer' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "0 False False False"


# -- batch ----------------------------------------------------------------------------------

def test_bake_many_reports_failures_and_goes_on(ctx, tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_bytes(b"v 0 0 0\nv 1 0 0\n")
    sources = [mesh_path("teapot"), tmp_path / "missing.obj", bad, (np.zeros((3, 3)), [[0, 1, 2]]), mesh_path("spot")]
    results = list(bake_many(sources, 8, context=ctx))
    assert [r.ok for r in results] == [True, False, False, False, True]
    assert "not found" in str(results[1].error) and isinstance(results[2].error, aogpu.MeshError)
    assert "zero area" in str(results[3].error)
    _same(results[4].volume, aogpu.bake(mesh_path("spot"), 8, context=ctx))


def test_expand_inputs(tmp_path):
    for name in ("b.obj", "a.ply", "notes.txt"):
        (tmp_path / name).write_text("x")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.obj").write_text("x")
    files, missing = expand_inputs([str(tmp_path), str(tmp_path / "**" / "*.obj"), str(tmp_path / "*.stl"),
                                    str(tmp_path / "sub" / "c.obj")])
    names = [f.relative_to(tmp_path).as_posix() for f in files]
    assert names == ["a.ply", "b.obj", "b.obj", "sub/c.obj", "sub/c.obj"]
    assert len(missing) == 1 and "no file matches" in str(missing[0][1])


def test_batch_cli(tmp_path, capsys):
    meshes = tmp_path / "in"
    meshes.mkdir()
    for name in ("teapot", "fandisk"):
        (meshes / f"{name}.obj").write_bytes(mesh_path(name).read_bytes())
    (meshes / "broken.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    out = tmp_path / "out"
    rc = main(["bake", str(meshes), str(mesh_path("spot")), str(tmp_path / "nothing*.obj"), "-r", "8",
               "-o", f"{out}/"])
    captured = capsys.readouterr()
    assert rc == 2
    assert sorted(p.name for p in out.iterdir()) == ["fandisk.npz", "spot.npz", "teapot.npz"]  # nothing partial
    errors = captured.err.strip().splitlines()
    assert any("broken.obj" in e for e in errors) and any("nothing*.obj" in e for e in errors)
    assert all(e.startswith("aogpu: error:") for e in errors if "aogpu bake" not in e)
    assert "3 of 5 baked" in captured.out.strip().splitlines()[-1]
    single = tmp_path / "single.npz"
    assert main(["bake", str(mesh_path("spot")), "-r", "8", "-o", str(single)]) == 0
    a, b = aogpu.load(single), aogpu.load(out / "spot.npz")
    assert np.array_equal(a.data, b.data) and a.settings == b.settings


def test_batch_cli_refuses_bad_settings_before_making_anything(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["bake", str(mesh_path("teapot")), str(mesh_path("spot")), "--combine", "nope", "-o", f"{out}/"])
    assert rc == 2 and "unknown combine" in capsys.readouterr().err and not out.exists()
    rc = main(["bake", str(mesh_path("teapot")), str(mesh_path("spot")), "--format", "npz", "--encoding", "rgba8",
               "-o", f"{out}/"])
    assert rc == 2 and "rgba8" in capsys.readouterr().err and not out.exists()
    rc = main(["bake", str(tmp_path), "-o", str(tmp_path / "v.npz")])  # a folder of meshes into one file
    assert rc == 2 and "give -o OUTDIR/" in capsys.readouterr().err and not (tmp_path / "v.npz").exists()


def test_batch_cli_refuses_two_inputs_writing_one_file(tmp_path, capsys):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "teapot.obj").write_bytes(mesh_path("teapot").read_bytes())
    rc = main(["bake", str(tmp_path / "a" / "teapot.obj"), str(mesh_path("teapot")), "-o", str(tmp_path / "o") + "/"])
    assert rc == 2 and "would both write" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_batch_interrupt_keeps_finished_outputs_and_names_the_rest(tmp_path, capsys, monkeypatch):
    import aogpu.batch as batch

    real = batch.bake
    calls = []

    def bake_then_interrupt(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "bake", bake_then_interrupt)
    out = tmp_path / "out"
    rc = main(["bake", str(mesh_path("teapot")), str(mesh_path("fandisk")), str(mesh_path("spot")), "-r", "8",
               "-o", f"{out}/"])
    assert rc == 130  # the interrupt reached main's handler (aogpu.interrupt), as for one bake
    assert [p.name for p in out.iterdir()] == ["teapot.npz"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aogpu: interrupted; not done: "), err  # one line
    assert "fandisk.obj" in err[0] and "spot.obj" in err[0] and "teapot.obj" not in err[0]
