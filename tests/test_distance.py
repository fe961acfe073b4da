"""The distance-field stage (aogpu/distance.py) against its numpy reference and brute force."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from aogpu import distance as ds
from aogpu import evaluate
from aogpu.grid import Grid
from aogpu.gpu_evaluate import volume_distance_gpu
from aogpu.mesh import load_mesh
from aogpu.options import BakeOptions
from aogpu.reference import distance as rd
from aogpu.voxelize import grid_vertices, occupied_box, read_covered, upload, voxelize


def icosphere(radius=1.0, subdivisions=2, center=(0.0, 0.0, 0.0)):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return load_mesh((m.vertices + np.asarray(center), m.faces))


def open_bowl():
    m = trimesh.creation.icosphere(subdivisions=2)
    keep = m.triangles_center[:, 2] < 0.3  # cut the cap off: an open mesh
    return load_mesh((m.vertices, m.faces[keep]))


def run_gpu(ctx, mesh, grid, method="rows", skip=True):
    """The GPU's field and intermediates; ``skip``: as a bake runs it, the propagation skipping
    the cells with no occupied cell upstream (the occupied box), else computing every cell."""
    cols = upload(ctx, grid, mesh, "columns")
    cov = voxelize(ctx, grid, cols)
    extra = ds.upload_distance(ctx, grid, mesh, ds.is_closed(mesh))
    result = ds.distance(ctx, grid, cols, cov.covered, extra, method, occupied_box(grid, mesh) if skip else None)
    try:
        out = ds.read_distance(grid, result, everything=True)
        out["covered"] = read_covered(grid, cov)
        return out
    finally:
        for r in (result, extra, cov, cols):
            r.release()


def brute_surface_distance(mesh, points):
    tri = mesh.triangles
    out = np.full(len(points), np.inf)
    for i in range(len(tri)):
        d = rd.point_triangle_distance(points, np.broadcast_to(tri[i], (len(points), 3, 3)))
        np.minimum(out, d, out=out)
    return out


def cell_centres(grid):
    nx, ny, nz = grid.resolution
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return grid.bounds[0] + (np.stack([x, y, z], -1).reshape(-1, 3) + 0.5) * grid.cell_size


def brute_edt(occupied, weights):
    """Exact Euclidean distance transform of the occupancy (in smallest-cell units), brute force."""
    occ = np.argwhere(occupied)[:, ::-1]  # (x, y, z)
    nz, ny, nx = occupied.shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    p = np.stack([x, y, z], -1).reshape(-1, 3)
    best = np.full(len(p), np.inf)
    for q in occ:
        np.minimum(best, ((p - q) ** 2 * weights).sum(axis=1), out=best)
    return np.sqrt(best).reshape(occupied.shape)


def test_is_closed():
    assert ds.is_closed(icosphere())
    assert not ds.is_closed(open_bowl())
    m = icosphere()
    flipped = m.faces.copy()
    flipped[0] = flipped[0, ::-1]  # one face wound the wrong way
    assert not ds.is_closed(load_mesh((m.vertices, flipped)))


def test_a_surface_split_at_seams_is_still_closed():
    """Vertices duplicated at the same position (an OBJ's texture seams, as trimesh loads
    them) do not open a surface; the same split with the copy moved does."""
    m = icosphere()
    faces = m.faces.copy()
    corner = int(faces[0, 0])
    vertices = np.vstack([m.vertices, m.vertices[corner]])
    users = np.flatnonzero((faces == corner).any(axis=1))[:2]  # two of its faces take the copy
    faces[users] = np.where(faces[users] == corner, len(vertices) - 1, faces[users])
    assert ds.is_closed(load_mesh((vertices, faces)))
    signed_zero = vertices.copy()
    signed_zero[corner, 0], signed_zero[-1, 0] = 0.0, -0.0  # the corner moved onto x = 0, its copy onto -0
    assert ds.is_closed(load_mesh((signed_zero, faces)))
    moved = vertices.copy()
    moved[-1] += 1e-3
    assert not ds.is_closed(load_mesh((moved, faces)))


def test_closed_shells_that_touch_are_closed():
    """Two cubes sharing a face (or an edge), each closed by its own vertices: the corners
    they share by position must not be welded into edges of four faces."""
    import trimesh

    for shift in ((1.0, 0.0, 0.0), (1.0, 1.0, 0.0)):
        b = trimesh.creation.box()
        c = trimesh.creation.box()
        c.apply_translation(shift)
        both = trimesh.util.concatenate([b, c])
        assert ds.is_closed(load_mesh((both.vertices, both.faces)))


def test_point_triangle_distance_against_dense_sampling(rng):
    tri = rng.normal(size=(1, 3, 3))
    u, v = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    keep = (u + v) <= 1
    samples = tri[0, 0] + u[keep, None] * (tri[0, 1] - tri[0, 0]) + v[keep, None] * (tri[0, 2] - tri[0, 0])
    pts = rng.normal(size=(50, 3)) * 2
    exact = rd.point_triangle_distance(pts, np.repeat(tri, 50, 0))
    dense = np.linalg.norm(pts[:, None] - samples[None], axis=2).min(axis=1)
    assert np.all(exact <= dense + 1e-12)
    assert np.all(dense - exact < 0.02)  # the sampling's spacing bounds its error


def test_propagation_against_brute_force_edt():
    """Danielsson's propagation never underestimates, is exact for one occupied cell, and its
    known errors on a real occupancy stay small (measured here, stated in BENCHMARKS.md)."""
    one = np.zeros((9, 10, 11), bool)
    one[4, 3, 7] = True
    w = np.array([1.0, 1.44, 1.21], np.float32)
    grid = Grid(np.array([[0, 0, 0], [11, 12, 11.0]]), (11, 10, 9))
    got = rd.propagate(one, w)
    best, _ = rd.resolve(grid, got, np.where(one, 0, -1), np.zeros((1, 3), np.float32), np.zeros((1, 3), int), w)
    assert np.all(best == 4 * 110 + 3 * 11 + 7)

    mesh = icosphere(1.0, 2)
    grid = BakeOptions(resolution=(20, 17, 23)).grid(mesh)
    field = rd.distance_field(grid, grid_vertices(grid, mesh), mesh.faces, closed=False)
    weights = ds.metric_weights(grid)
    exact = brute_edt(field["occupied"], weights.astype(np.float64))
    got = field["occupancy_distance"] / np.min(grid.cell_size)
    assert np.all(got >= exact - 1e-6)
    err = got - exact
    assert (err < 1e-6).mean() > 0.95
    assert err.max() < 0.5


def test_reference_accuracy_and_sign_on_a_sphere():
    mesh = icosphere(1.0, 3)
    grid = BakeOptions(resolution=16).grid(mesh)
    field = rd.distance_field(grid, grid_vertices(grid, mesh), mesh.faces, closed=True)
    exact = brute_surface_distance(mesh, cell_centres(grid)).reshape(grid.shape)
    cell = np.min(grid.cell_size)
    err = (np.abs(field["distance"]) - exact) / cell
    assert err.min() > -1e-6  # a distance to a real triangle is never below the exact one
    assert np.abs(err).mean() <= 0.1 and np.abs(err).max() <= 1.0
    inside = np.linalg.norm(cell_centres(grid), axis=1).reshape(grid.shape) < 1.0
    far = exact > cell
    assert np.all((field["distance"] < 0)[far] == inside[far])
    assert inside.sum() > 100


@pytest.mark.parametrize("method, skip", [("rows", True), ("planes", True), ("rows", False)])
def test_gpu_matches_reference(ctx, method, skip):
    mesh = icosphere(1.0, 2, center=(0.1, -0.2, 0.05))
    grid = BakeOptions(resolution=(19, 14, 17)).grid(mesh)  # non-cubic cells, odd sizes
    box = occupied_box(grid, mesh)
    assert np.all(box[0] > 0) and np.all(box[1] < np.array(grid.resolution) - 1)  # something to skip
    gpu = run_gpu(ctx, mesh, grid, method, skip)
    ref = rd.distance_field(grid, grid_vertices(grid, mesh), mesh.faces, closed=True)
    assert np.array_equal(gpu["covered"], ref["occupied"])
    assert np.array_equal(gpu["nearest"], ref["nearest"])  # the integer propagation: exact
    assert np.array_equal(gpu["nearest_cell"], ref["nearest_cell"])
    assert np.array_equal(gpu["winding"], ref["winding"])
    # The triangle choices compare float32 distances on the GPU with float64 in numpy, so a
    # near tie can go either way; every GPU value is the exact distance to its own triangle.
    cell = np.min(grid.cell_size)
    tri = gpu["refined_triangle"].astype(np.int64).ravel()
    own = rd.point_triangle_distance(cell_centres(grid), mesh.triangles[tri]).reshape(grid.shape)
    np.testing.assert_allclose(np.abs(gpu["distance"]), own, atol=1e-4 * cell)
    # The resolve's first estimate (an image that the refine reads) as close as the reference's.
    first, want = (np.asarray(t, dtype=np.int64).ravel() for t in (gpu["best_triangle"], ref["best_tri"]))
    assert first.max() < len(mesh.faces)
    np.testing.assert_allclose(rd.point_triangle_distance(cell_centres(grid), mesh.triangles[first]),
                               rd.point_triangle_distance(cell_centres(grid), mesh.triangles[want]), atol=1e-4 * cell)
    # Where the nearest point is a vertex shared by several triangles they tie exactly, so
    # the triangles may differ; the distances may not, beyond a near tie's consequences.
    diff = np.abs(gpu["distance"] - ref["distance"]) / cell
    assert diff.max() < 0.1 and diff.mean() < 0.005


def test_open_mesh_is_unsigned(ctx):
    mesh = open_bowl()
    grid = BakeOptions(resolution=12).grid(mesh)
    gpu = run_gpu(ctx, mesh, grid)
    assert gpu["distance"].min() >= 0.0
    ref = rd.distance_field(grid, grid_vertices(grid, mesh), mesh.faces, closed=False)
    assert np.abs(gpu["distance"] - ref["distance"]).max() < 0.1 * np.min(grid.cell_size)


def test_library_lookup_gpu_matches_numpy(ctx, rng):
    field = rng.normal(size=(5, 6, 7)).astype(np.float32)
    bounds = np.array([[-1.0, 0.0, 2.0], [1.0, 3.0, 2.5]])
    angle = 0.7
    rot = np.eye(4)
    rot[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    model = rot @ np.diag([2.0, 2.0, 2.0, 1.0])
    model[:3, 3] = (0.5, -1.0, 3.0)
    w2v = evaluate.uvw_matrix(bounds) @ np.linalg.inv(model)
    mesh_pts = rng.uniform(bounds[0] - 0.6, bounds[1] + 0.6, (400, 3))
    world = mesh_pts @ model[:3, :3].T + model[:3, 3]
    got = volume_distance_gpu(ctx, field, w2v, world, 2.0)
    want = evaluate.volume_distance(field, bounds, world, w2v, 2.0)
    np.testing.assert_allclose(got, want, atol=1e-4)
    # Outside the box the value is the world distance to the box where the field is small.
    lo, hi = bounds
    outside = np.any((mesh_pts < lo) | (mesh_pts > hi), axis=1)
    box = np.linalg.norm(mesh_pts - np.clip(mesh_pts, lo, hi), axis=1) * 2.0
    assert np.all(want[outside] >= box[outside] - 1e-9)


def test_bake_api_and_reference(ctx):
    import aogpu

    mesh = icosphere(0.8, 2, center=(0.2, 0.0, -0.1))
    vol = aogpu.bake(mesh, 12, distance=True, context=ctx)
    assert vol.distance.shape == (12, 12, 12) and vol.distance.dtype == np.float32
    assert vol.settings["distance"]["signed"] and vol.settings["distance"]["units"] == "mesh"
    assert "distance" in vol.timings and vol.timings["total"] >= vol.timings["distance"]
    ref = aogpu.reference.bake(mesh, 12, distance=True)
    assert np.abs(vol.distance - ref.distance).max() < 0.1 * np.min(vol.grid.cell_size)
    np.testing.assert_array_equal(vol.data, aogpu.bake(mesh, 12, context=ctx).data)  # AO unchanged
    assert aogpu.bake(mesh, 12, context=ctx).distance is None
    bowl = aogpu.bake(open_bowl(), 10, distance=True, context=ctx)
    assert not bowl.settings["distance"]["signed"] and bowl.distance.min() >= 0


@pytest.mark.parametrize("sweep_method", ["rows", "planes"])
def test_the_solid_angle_bake_has_the_sweep_s_distance_field(ctx, sweep_method):
    import aogpu

    for mesh, res, two_sided in ((icosphere(0.8, 2, center=(0.2, 0.0, -0.1)), 12, False),
                                 (open_bowl(), (10, 7, 9), True)):
        opts = dict(distance=True, two_sided=two_sided, sweep_method=sweep_method, context=ctx)
        angle = aogpu.bake(mesh, res, propagation="solid-angle", **opts)
        swept = aogpu.bake(mesh, res, **opts)
        np.testing.assert_array_equal(angle.distance, swept.distance)
        assert angle.settings["distance"] == swept.settings["distance"]
        assert "distance" in angle.timings and angle.timings["total"] >= angle.timings["distance"]
        # The field leaves the occlusion as it was.
        np.testing.assert_array_equal(angle.data, aogpu.bake(mesh, res, propagation="solid-angle",
                                                             two_sided=two_sided, context=ctx).data)


def test_bad_input_gets_the_bakes_errors(ctx):
    import aogpu
    from aogpu.bake import check_device
    from aogpu.errors import GridError, MeshError
    from aogpu.memory import VOXELISED_BYTES_PER_CELL, estimate_memory, with_distance, with_solid_angle

    with pytest.raises(MeshError, match="no triangles"):
        aogpu.bake((np.eye(3), np.zeros((0, 3), int)), 8, distance=True, context=ctx)
    with pytest.raises(GridError, match="distance"):
        aogpu.BakeOptions(distance="yes")

    class Big:
        max_3d_texture_size = 4096
        max_storage_block_size = 1 << 40

    grid = Grid.make([[0, 0, 0], [1, 1, 1]], (4, 4, 1025))
    check_device(BakeOptions(), grid, Big())  # occlusion alone: fine
    with pytest.raises(GridError, match="largest the distance stage holds"):
        check_device(BakeOptions(distance=True), grid, Big())
    tri = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]))
    for propagation in ("sweep", "solid-angle"):
        with pytest.raises(GridError, match="no cell of the grid meets the mesh"):
            aogpu.bake(tri, 8, distance=True, bounds=[[5, 5, 5], [6, 6, 6]], context=ctx,
                       propagation=propagation)
        with pytest.raises(MeshError, match="no triangles"):
            aogpu.bake((np.eye(3), np.zeros((0, 3), int)), 8, distance=True, context=ctx,
                       propagation=propagation)
    plain = estimate_memory(64, 3, 1)
    need = with_distance(plain, 64, 1)
    assert need.device > plain.device
    with pytest.raises(GridError, match="memory budget"):  # fits without the field, not with it
        aogpu.bake(tri, 64, distance=True, context=ctx, memory_budget=plain.total + 1)
    angle = with_solid_angle(plain, 64)
    angle_need = with_solid_angle(need, 64, voxelised=True)
    # The field adds its own buffers and, under the solid angle, the voxeliser's output.
    assert angle_need.device - angle.device == need.device - plain.device + VOXELISED_BYTES_PER_CELL * 64 ** 3
    with pytest.raises(GridError, match="memory budget"):
        aogpu.bake(tri, 64, distance=True, propagation="solid-angle", context=ctx,
                   memory_budget=angle.total + 1)
    aogpu.bake(tri, 64, distance=True, propagation="solid-angle", context=ctx, memory_budget=angle_need.total)


@pytest.mark.parametrize("suffix,encoding", [(".ktx2", "r16f"), (".ktx2", "r32f"), (".exr", "r16f"),
                                             (".exr", "r32f"), (".raw", "r32f")])
def test_distance_files_round_trip(ctx, tmp_path, suffix, encoding):
    import aogpu
    from aogpu.export.distance import read_distance, write_distance

    vol = aogpu.bake(icosphere(), 10, distance=True, context=ctx)
    saved = aogpu.load(vol.save(tmp_path / "v.npz"))
    np.testing.assert_array_equal(saved.distance, vol.distance)
    assert saved.settings["distance"] == vol.settings["distance"]
    path = write_distance(saved, tmp_path / f"d{suffix}", encoding)
    field, meta = read_distance(path)
    tol = 0 if encoding == "r32f" else 1e-3 * np.abs(vol.distance).max()
    np.testing.assert_allclose(field, vol.distance, atol=tol)
    assert meta["field"] == "distance" and meta["distance"]["signed"] and meta["distance"]["units"] == "mesh"
    assert meta["resolution"] == [10, 10, 10] and meta["encoding"]["name"] == encoding
    if suffix == ".ktx2":
        blob = path.read_bytes()
        assert struct_unpack("<I", blob, 12) == {"r16f": 76, "r32f": 100}[encoding]  # VK_FORMAT_R16/R32_SFLOAT


def struct_unpack(fmt, blob, offset):
    import struct

    return struct.unpack_from(fmt, blob, offset)[0]


def test_export_cli_and_refusals(ctx, tmp_path, capsys):
    import aogpu
    from aogpu.cli import main

    mesh_file = tmp_path / "s.obj"
    m = trimesh.creation.icosphere(subdivisions=1)
    m.export(mesh_file)
    assert main(["bake", str(mesh_file), "-r", "8", "--distance-field", "-o", str(tmp_path / "s.npz")]) == 0
    assert aogpu.load(tmp_path / "s.npz").distance is not None
    assert "| distance " in capsys.readouterr().out  # the stage's time is on the bake's line
    assert main(["bake", str(mesh_file), "-r", "8", "--distance-field", "--propagation", "solid-angle",
                 "-o", str(tmp_path / "a.npz")]) == 0
    angle = aogpu.load(tmp_path / "a.npz")
    assert angle.settings["propagation"] == "solid-angle"
    np.testing.assert_array_equal(angle.distance, aogpu.load(tmp_path / "s.npz").distance)
    assert main(["export", str(tmp_path / "s.npz"), "--field", "distance", "-o", str(tmp_path / "s.ktx2")]) == 0
    assert "signed" in capsys.readouterr().out
    assert main(["bake", str(mesh_file), "-r", "8", "-o", str(tmp_path / "plain.npz")]) == 0
    capsys.readouterr()
    assert main(["export", str(tmp_path / "plain.npz"), "--field", "distance", "-o", str(tmp_path / "p.ktx2")]) == 2
    assert "no distance field" in capsys.readouterr().err
    assert not (tmp_path / "p.ktx2").exists()


def test_renderer_soft_shadow_through_the_field(ctx):
    import aogpu
    from aogpu.render.figure import View, standard_scene
    from aogpu.render.renderer import Renderer

    mesh = icosphere(1.0, 2)
    with_field = aogpu.bake(mesh, 16, distance=True, context=ctx)
    scene, _ = standard_scene(mesh, with_field, View(azimuth=200, elevation=35))
    with Renderer((96, 72), ctx) as r:
        plain = r.render(scene)
        shadowed = r.render(scene, shadows=True)
        without_field = aogpu.bake(mesh, 16, context=ctx)
        scene2, _ = standard_scene(mesh, without_field, View(azimuth=200, elevation=35))
        no_field = r.render(scene2, shadows=True)
    np.testing.assert_array_equal(no_field, plain)  # objects without a field cast no shadow
    darker = (plain - shadowed)[..., :3].max(axis=-1)
    assert (shadowed[..., :3] <= plain[..., :3] + 1e-6).all()  # a shadow only takes light away
    assert (darker > 0.05).mean() > 0.02  # and it falls somewhere visible (the ground behind)


def test_too_many_triangles_for_the_metric_texture(ctx, monkeypatch, shared_meshes):
    """The metric triangles are texture rows of METRIC_TRIANGLES_PER_ROW: a mesh needing more rows
    than GL_MAX_TEXTURE_SIZE is refused with a GridError, not a GL error. The bunny at one
    triangle a row stands in for the 33 million triangles the real layout holds on llvmpipe."""
    import aogpu
    from aogpu.errors import GridError

    mesh = load_mesh(shared_meshes / "stanford-bunny.obj")
    monkeypatch.setattr(ds, "METRIC_TRIANGLES_PER_ROW", 1)
    if len(mesh.faces) <= int(ctx.gl.info["GL_MAX_TEXTURE_SIZE"]):
        pytest.skip("this device's textures hold the bunny's triangles one a row")
    with pytest.raises(GridError, match="GL_MAX_TEXTURE_SIZE"):
        aogpu.bake(mesh, 8, context=ctx, distance=True)
    assert ctx.gl.error == "GL_NO_ERROR"


@pytest.mark.parametrize("propagation", ["sweep", "solid-angle"])
def test_any_mesh_size_float32_holds_gets_its_field_and_the_rest_is_refused(ctx, propagation, shared_meshes):
    """The field is float32 in mesh units. From 1e-20 to 1e20 a scaled mesh's field is the
    unscaled one's, scaled (the passes work in cells; measured within 2e-6 cell). A 1e-300 mesh's
    distances would all underflow to 0 and a 1e140 one's overflow (it was reported as "no cell
    meets the mesh"): both are refused before anything is baked, with what to do."""
    import aogpu
    from aogpu.errors import GridError

    m = aogpu.load_mesh(shared_meshes / "fandisk.obj")
    base = aogpu.bake(m, 16, context=ctx, distance=True, propagation=propagation)
    cell = float(np.min(base.bounds[1] - base.bounds[0])) / 16
    for scale in (1e-20, 1e20):
        vol = aogpu.bake(aogpu.load_mesh((m.vertices * scale, m.faces)), 16, context=ctx, distance=True,
                         propagation=propagation)
        np.testing.assert_allclose(vol.distance / scale, base.distance, rtol=0, atol=1e-5 * cell)
    for scale in (1e-300, 1e140):
        with pytest.raises(GridError, match="float32 in mesh units"):
            aogpu.bake(aogpu.load_mesh((m.vertices * scale, m.faces)), 16, context=ctx, distance=True,
                       propagation=propagation)
