"""Every GPU stage against aogpu.reference, on the shared meshes and on synthetic grids.

Tolerances and why:
* coverage: exact, cell for cell. Where a triangle merely touches a cell (closed-box test),
  float32 rounding on the GPU may decide differently from float64; such cells are found by
  re-running the reference with the box shrunk and grown by 1e-4 cells, and only they may
  differ (on the shared meshes none do).
* seeds and swept values: 1e-5 absolute (float32 against float64; measured about 2e-7).
* encoded xyz: normalising ``D`` amplifies its float32 error by ``W / max(|D|, eps)``, so xyz
  gets 1e-5 plus that amplification of a 1e-6 error in ``D``; ``W`` gets 1e-5.
"""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
from aogpu import reference as ref
from aogpu.options import BakeOptions
from aogpu.encode import encode, read_volume
from aogpu.gl.octants import upload_octants
from aogpu.grid import COMBINE_MODES, DIRECTION_EPSILON, OCTANT_SIGNS, Grid
from aogpu.mesh import load_mesh
from aogpu.sweep import SWEEP_METHODS
from aogpu.sweep import choose_method as choose_sweep
from aogpu.gl.scan import SCAN_BLOCK, exclusive_scan
from aogpu.voxelize import (SETUPS, VOXELIZE_METHODS, choose_method, choose_setup, face_normals, grid_vertices,
                            occupied_box, read_covered, read_seeds, upload, voxelize)
from conftest import MESH_NAMES, mesh_path
from robust_helpers import gpu_sweep

TOUCH_MARGIN = 1e-4
VALUE_TOL = 1e-5


def gpu_coverage(ctx, grid, mesh, two_sided=False, method="raster"):
    up = upload(ctx, grid, mesh, method)
    cov = voxelize(ctx, grid, up, two_sided)
    try:
        return read_seeds(grid, cov), read_covered(grid, cov)
    finally:
        up.release()
        cov.release()


def assert_coverage_matches_reference(grid, mesh, seeds_gpu, covered_gpu, two_sided=False):
    args = (grid, grid_vertices(grid, mesh), mesh.faces, face_normals(mesh), two_sided)
    seeds_ref, covered_ref = ref.voxelize(*args)
    seeds_in, covered_in = ref.voxelize(*args, half=0.5 - TOUCH_MARGIN)
    seeds_out, covered_out = ref.voxelize(*args, half=0.5 + TOUCH_MARGIN)
    ambiguous = covered_in != covered_out
    assert np.array_equal(covered_gpu[~ambiguous], covered_ref[~ambiguous]), (
        f"{int((covered_gpu != covered_ref)[~ambiguous].sum())} cells differ outside touch cases")
    assert np.all(covered_in <= covered_gpu) and np.all(covered_gpu <= covered_out)
    assert np.all(seeds_gpu >= seeds_in - VALUE_TOL) and np.all(seeds_gpu <= seeds_out + VALUE_TOL)
    return covered_ref, ambiguous


def test_glsl_conventions_match_python(ctx):
    shader = ctx.compute("tools/conventions_probe.comp")
    out = ctx.gl.buffer(reserve=8 * 16)
    out.bind_to_storage_buffer(0)
    shader.run(1)
    got = np.frombuffer(out.read(), dtype=np.float32).reshape(8, 4)
    out.release()
    np.testing.assert_array_equal(got[:, :3], OCTANT_SIGNS)
    np.testing.assert_allclose(got[:, 3], DIRECTION_EPSILON, rtol=1e-6)


@pytest.mark.parametrize("method", VOXELIZE_METHODS)
@pytest.mark.parametrize("res", [32, 64])
@pytest.mark.parametrize("name", MESH_NAMES)
def test_voxelize_shared_meshes(ctx, name, res, method):
    mesh = load_mesh(mesh_path(name))
    grid = BakeOptions(resolution=res).grid(mesh)
    seeds, covered = gpu_coverage(ctx, grid, mesh, method=method)
    covered_ref, ambiguous = assert_coverage_matches_reference(grid, mesh, seeds, covered)
    assert covered.sum() > 0.5 * res * res  # a surface, not a speck
    # Every triangle lands somewhere: each triangle's centroid cell is covered.
    cent = grid_vertices(grid, mesh)[mesh.faces].astype(np.float64).mean(axis=1)
    idx = np.clip(np.floor(cent).astype(int), 0, np.array(grid.resolution) - 1)
    assert covered[idx[:, 2], idx[:, 1], idx[:, 0]].all()
    # The sweep's skip box holds every covered cell.
    box = occupied_box(grid, mesh)
    zz, yy, xx = np.nonzero(covered)
    cells = np.stack([xx, yy, zz], axis=1)
    assert np.all(cells >= box[0]) and np.all(cells <= box[1])


@pytest.mark.parametrize("method", VOXELIZE_METHODS)
def test_voxelize_fandisk_faces_on_cell_planes(ctx, method):
    # Bounds chosen so x = 0 and z = 0, where fandisk has large flat faces, fall exactly on
    # cell boundaries (cells of 0.125, exactly representable).
    mesh = load_mesh(mesh_path("fandisk"))
    bounds = [[-1.0, 11.0, -4.0], [6.0, 19.0, 1.0]]
    grid = Grid.make(bounds, (56, 64, 40))
    gv = grid_vertices(grid, mesh)
    on_x = np.all(gv[mesh.faces][:, :, 0] == 8.0, axis=1)
    on_z = np.all(gv[mesh.faces][:, :, 2] == 32.0, axis=1)
    assert on_x.sum() > 10 and on_z.sum() > 10, "expected fandisk faces on the planes x=0, z=0"
    seeds, covered = gpu_coverage(ctx, grid, mesh, method=method)
    assert_coverage_matches_reference(grid, mesh, seeds, covered)
    # Both sides of each plane are covered where its faces lie.
    for faces, axis, plane in ((on_x, 0, 8), (on_z, 2, 32)):
        c = gv[mesh.faces[faces]].mean(axis=1)
        cells = np.floor(c).astype(int)
        for side in (plane - 1, plane):
            cells[:, axis] = side
            assert covered[cells[:, 2], cells[:, 1], cells[:, 0]].all()


@pytest.mark.parametrize("method", VOXELIZE_METHODS)
def test_voxelize_single_triangle_on_a_plane_and_subcell_triangles(ctx, method):
    grid = Grid.make([[0, 0, 0], [8, 8, 8]], 8)
    # Exactly representable corners: the hypotenuse x + y = 8 touches five cell corners, and
    # a closed test counts those cells too (26 cells per layer, both layers of the plane).
    verts = np.array([[1.25, 1.25, 4.0], [6.75, 1.25, 4.0], [1.25, 6.75, 4.0],
                      [2.41, 5.42, 6.43], [2.42, 5.43, 6.43], [2.41, 5.43, 6.44]])
    mesh = load_mesh((verts, [[0, 1, 2], [3, 4, 5]]))
    seeds, covered = gpu_coverage(ctx, grid, mesh, method=method)
    assert_coverage_matches_reference(grid, mesh, seeds, covered)
    assert covered[3].sum() == covered[4].sum() == 26
    assert covered[3, 6, 2] and not covered[3, 6, 3]  # corner (2, 6) touches; (3, 6) is beyond
    assert covered[6, 5, 2] and covered.sum() == 53  # the sub-cell triangle fills one cell


@pytest.mark.parametrize("method", VOXELIZE_METHODS)
def test_voxelize_two_sided(ctx, method):
    mesh = load_mesh(mesh_path("plant2"))
    grid = BakeOptions(resolution=32).grid(mesh)
    seeds, covered = gpu_coverage(ctx, grid, mesh, two_sided=True, method=method)
    assert_coverage_matches_reference(grid, mesh, seeds, covered, two_sided=True)


def test_voxelize_methods_agree_bit_for_bit_and_triangles_outside_are_skipped(ctx):
    # Explicit bounds that cut the teapot: triangles outside the grid must simply not land.
    mesh = load_mesh(mesh_path("teapot"))
    grid = Grid.make([[-1.0, 0.5, -1.0], [2.0, 2.5, 1.5]], (20, 13, 17))
    raster = gpu_coverage(ctx, grid, mesh, method="raster")
    columns = gpu_coverage(ctx, grid, mesh, method="columns")
    np.testing.assert_array_equal(raster[0], columns[0])
    np.testing.assert_array_equal(raster[1], columns[1])
    assert_coverage_matches_reference(grid, mesh, *columns)


# (choose, env var, on CPU, on GPU, the other choice, a bad one, what the error calls it)
DEVICE_CHOICES = [
    (choose_method, "AOGPU_VOXELIZE", "columns", "raster", "raster", "splat", "voxelisation method"),
    (choose_setup, "AOGPU_SETUP", "host", "gpu", "gpu", "cpu", "triangle setup"),
    (choose_sweep, "AOGPU_SWEEP", "rows", "planes", "planes", "diagonal", "sweep method"),
]


@pytest.mark.parametrize("choose, env, on_cpu, on_gpu, other, bad, what", DEVICE_CHOICES,
                         ids=["voxelize", "setup", "sweep"])
def test_per_device_choice(ctx, monkeypatch, choose, env, on_cpu, on_gpu, other, bad, what):
    """Each per-device layout: the device's default, an explicit choice, the env var, a typed error."""
    monkeypatch.delenv(env, raising=False)
    assert choose(ctx) == (on_cpu if ctx.is_software else on_gpu)
    assert choose(ctx, other) == other
    monkeypatch.setenv(env, other)
    assert choose(ctx) == other
    with pytest.raises(aogpu.GridError, match=f"unknown {what} '{bad}'"):
        choose(ctx, bad)


# -- triangle setup of the columns layout: GPU passes against the numpy setup ----------------
def _uploads_alike(ctx, grid, mesh) -> int:
    host, gpu = upload(ctx, grid, mesh, "columns", setup="host"), upload(ctx, grid, mesh, "columns", setup="gpu")
    try:
        assert host.n_pairs == gpu.n_pairs and set(host.buffers) == set(gpu.buffers)
        for name, buf in host.buffers.items():
            assert buf.read() == gpu.buffers[name].read(), name
        return host.n_pairs
    finally:
        host.release()
        gpu.release()


@pytest.mark.parametrize("name", MESH_NAMES)
def test_gpu_triangle_setup_matches_the_host_byte_for_byte(ctx, name):
    mesh = load_mesh(mesh_path(name))
    for res in (8, (20, 33, 17), 64):
        assert _uploads_alike(ctx, BakeOptions(resolution=res).grid(mesh), mesh) > 0


def test_gpu_triangle_setup_clips_to_the_grid_and_handles_no_pairs(ctx):
    mesh = load_mesh(mesh_path("teapot"))
    # Bounds cutting the mesh (first columns clipped at 0, counts clipped at the far side) ...
    assert _uploads_alike(ctx, Grid.make([[-1.0, 0.5, -1.0], [2.0, 2.5, 1.5]], (20, 13, 17)), mesh) > 0
    # ... and a grid beside it: no pair at all, so no per-pair index either.
    far = Grid.make([[50.0, 50.0, 50.0], [51.0, 51.0, 51.0]], (8, 8, 8))
    assert _uploads_alike(ctx, far, mesh) == 0
    assert "pair_triangle" not in upload(ctx, far, mesh, "columns", setup="gpu").buffers


def test_gpu_triangle_setup_bakes_the_same_volumes(ctx, monkeypatch):
    import aogpu.voxelize as vox

    path = mesh_path("fandisk")  # closed: the distance field's sign pass too; a path keeps no upload
    want, ran = {}, []
    for name in ("_setup_on_gpu", "_setup_on_host"):
        real = getattr(vox, name)
        monkeypatch.setattr(vox, name, lambda *a, _real=real, _name=name: ran.append(_name) or _real(*a))
    for setup in SETUPS:
        monkeypatch.setenv("AOGPU_SETUP", setup)
        ran.clear()
        want[setup] = [aogpu.bake(path, 16, context=ctx, voxelize_method="columns", distance=True),
                       aogpu.bake(path, 16, context=ctx, propagation="solid-angle")]
        assert ran == [f"_setup_on_{setup}"] * 2  # each bake built its layout where it was told
    for host, gpu in zip(want["host"], want["gpu"]):
        assert host.data.tobytes() == gpu.data.tobytes()
    assert want["host"][0].distance.tobytes() == want["gpu"][0].distance.tobytes()


def test_gpu_setup_is_only_used_where_its_uint32_sums_cannot_wrap():
    from aogpu.voxelize import _pairs_fit_uint32

    grid = Grid.make([[0, 0, 0], [1, 1, 1]], (2048, 4, 2048))  # at most 2048 * 2048 columns a triangle
    assert _pairs_fit_uint32(grid, 1023) and not _pairs_fit_uint32(grid, 1024)  # 1024 * 2^22 = 2^32


@pytest.mark.parametrize("n", [1, SCAN_BLOCK - 1, SCAN_BLOCK, SCAN_BLOCK + 1, SCAN_BLOCK * SCAN_BLOCK + 3])
def test_gpu_exclusive_scan_matches_cumsum(ctx, rng, n):
    values = rng.integers(0, 4096, n, dtype=np.uint32)  # the total stays below 2^32
    buf = ctx.gl.buffer(values.tobytes())
    try:
        exclusive_scan(ctx, buf, n)
        got = np.frombuffer(buf.read(), dtype=np.uint32)
    finally:
        buf.release()
    want = np.concatenate([[0], np.cumsum(values, dtype=np.uint64)[:-1]]).astype(np.uint32)
    np.testing.assert_array_equal(got, want)


def run_sweep(ctx, seeds: np.ndarray, combine: str, method: str = "rows", occupied=None,
              exclude_self: bool = True) -> np.ndarray:
    return gpu_sweep(ctx, seeds, combine, exclude_self, method=method, occupied=occupied)


@pytest.mark.parametrize("exclude_self", [True, False])
@pytest.mark.parametrize("method", SWEEP_METHODS)
@pytest.mark.parametrize("combine", COMBINE_MODES)
@pytest.mark.parametrize("shape", [(9, 33, 17), (1, 1, 1), (5, 1, 12), (40, 40, 40)])
def test_sweep_synthetic_grids(ctx, rng, combine, shape, method, exclude_self):
    seeds = (rng.uniform(0, 1, (8,) + shape) * (rng.uniform(0, 1, (8,) + shape) < 0.2)).astype(np.float32)
    np.testing.assert_allclose(run_sweep(ctx, seeds, combine, method, exclude_self=exclude_self),
                               ref.sweep(seeds, combine, exclude_self), rtol=0, atol=VALUE_TOL)


@pytest.mark.parametrize("method", SWEEP_METHODS)
def test_sweep_skipping_upstream_of_the_occupied_box_changes_nothing(ctx, rng, method):
    shape = (11, 14, 13)
    seeds = np.zeros((8,) + shape, np.float32)
    box = np.array([[3, 5, 2], [9, 10, 6]])  # (x, y, z) inclusive
    sub = (slice(None), slice(box[0, 2], box[1, 2] + 1), slice(box[0, 1], box[1, 1] + 1),
           slice(box[0, 0], box[1, 0] + 1))
    seeds[sub] = rng.uniform(0, 1, seeds[sub].shape) * (rng.uniform(0, 1, seeds[sub].shape) < 0.3)
    skipped = run_sweep(ctx, seeds, "willmott", method, occupied=box)
    np.testing.assert_array_equal(skipped, run_sweep(ctx, seeds, "willmott", method))
    np.testing.assert_allclose(skipped, ref.sweep(seeds), rtol=0, atol=VALUE_TOL)
    empty = np.array([[0, 0, 0], [-1, -1, -1]])
    np.testing.assert_array_equal(run_sweep(ctx, np.zeros_like(seeds), "willmott", method, empty), 0.0)


def test_bake_layouts_and_skips_agree_bit_for_bit(ctx):
    path = mesh_path("plant2")
    base = aogpu.bake(path, 24, voxelize_method="raster", sweep_method="rows", skip_empty=False,
                      keep_octants=True, context=ctx)
    for vm in VOXELIZE_METHODS:
        for sm in SWEEP_METHODS:
            for skip in (False, True):
                v = aogpu.bake(path, 24, voxelize_method=vm, sweep_method=sm, skip_empty=skip,
                               keep_octants=True, context=ctx)
                np.testing.assert_array_equal(v.octants, base.octants, err_msg=f"{vm} {sm} {skip}")
                np.testing.assert_array_equal(v.data, base.data)


def test_sweep_solid_and_empty(ctx):
    shape = (8, 24, 24, 24)
    np.testing.assert_array_equal(run_sweep(ctx, np.zeros(shape, np.float32), "scaled"), 0.0)
    full = np.ones(shape, np.float32)
    np.testing.assert_array_equal(run_sweep(ctx, full, "willmott", exclude_self=False), 1.0)
    # Leaving its own seed out, a solid cell sees Willmott's C(1, 1, 1) = 2/3 from its three
    # full upstream neighbours (octant 7 runs along +x+y+z); the grid's first cell sees none.
    seen = run_sweep(ctx, full, "willmott")
    np.testing.assert_allclose(seen[7, 1:, 1:, 1:], 2.0 / 3.0, rtol=0, atol=1e-7)
    assert seen[7, 0, 0, 0] == 0.0


def assert_encoded_close(got: np.ndarray, want: np.ndarray, swept: np.ndarray):
    np.testing.assert_allclose(got[..., 3], want[..., 3], rtol=0, atol=VALUE_TOL)
    d = -np.einsum("ozyx,oc->zyxc", swept.astype(np.float64), OCTANT_SIGNS)
    gain = want[..., 3] / np.maximum(np.linalg.norm(d, axis=-1), DIRECTION_EPSILON)
    tol = VALUE_TOL + 4e-6 * gain
    err = np.abs(got[..., :3] - want[..., :3]).max(axis=-1)
    assert np.all(err <= tol), f"worst xyz error {err.max():.3g}"


def test_encode_synthetic(ctx, rng):
    shape = (6, 7, 5)
    swept = rng.uniform(0, 1, (8,) + shape).astype(np.float32)
    swept[:, 0] = 0.25  # isotropic layer: no direction
    nz, ny, nx = shape
    grid = Grid.make([[0, 0, 0], [nx, ny, nz]], (nx, ny, nz))
    buf = upload_octants(ctx, grid.resolution, swept)
    tex = encode(ctx, grid, buf)
    got = read_volume(grid, tex)
    buf.release()
    tex.release()
    assert_encoded_close(got, ref.encode(swept), swept)
    np.testing.assert_array_equal(got[0, ..., :3], 0.0)


@pytest.mark.parametrize("res", [32, 64])
@pytest.mark.parametrize("name", MESH_NAMES)
def test_bake_matches_reference_bake(ctx, name, res):
    gpu = aogpu.bake(mesh_path(name), res, keep_octants=True, context=ctx)
    cpu = ref.bake(mesh_path(name), res, keep_octants=True)
    assert gpu.data.shape == cpu.data.shape == (res, res, res, 4)
    np.testing.assert_array_equal(gpu.bounds, cpu.bounds)
    np.testing.assert_allclose(gpu.octants, cpu.octants, rtol=0, atol=VALUE_TOL)
    assert_encoded_close(gpu.data, cpu.data, gpu.octants)
    assert gpu.W.max() > 0.3  # the mesh occludes something
    assert set(gpu.timings) >= {"upload", "voxelize", "sweep", "encode", "readback", "total"}


def test_bake_options_match_reference(ctx):
    path = mesh_path("teapot")
    for kwargs in ({"two_sided": True}, {"combine": "average"}, {"resolution": (17, 33, 9)},
                   {"resolution": 20, "bounds": [[-4, -1, -3], [4, 4, 3]]}, {"eps": 2.0, "resolution": 16}):
        kw = dict(kwargs)
        res = kw.pop("resolution", 24)
        gpu = aogpu.bake(path, res, keep_octants=True, context=ctx, **kw)
        cpu = ref.bake(path, res, keep_octants=True, **kw)
        np.testing.assert_allclose(gpu.octants, cpu.octants, rtol=0, atol=VALUE_TOL, err_msg=str(kwargs))
        assert_encoded_close(gpu.data, cpu.data, gpu.octants)


def test_bake_is_deterministic(ctx):
    a = aogpu.bake(mesh_path("spot"), 32, context=ctx)
    b = aogpu.bake(mesh_path("spot"), 32, context=ctx)
    np.testing.assert_array_equal(a.data, b.data)


def test_bake_rejects_resolution_above_device_limit(ctx, monkeypatch):
    monkeypatch.setattr(type(ctx), "max_3d_texture_size", property(lambda self: 64))
    with pytest.raises(aogpu.GridError, match=r"exceeds this device's largest 3D texture \(64\)"):
        aogpu.bake(mesh_path("spot"), (65, 2, 2), context=ctx)


def test_glsl_directed_occlusion_matches_numpy(ctx, rng):
    from aogpu.evaluate import directed_occlusion
    from aogpu.gpu_evaluate import directed_occlusion_gpu

    n = 50_000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    w = rng.uniform(0, 1, n)
    r = np.where(np.arange(n) < n // 2, 1.0, rng.uniform(0, 1, n))
    w[:100] = [0.0, 1.0, 0.5, 1e-7] * 25  # the branch edges
    dsa = np.concatenate([d * (w * r)[:, None], w[:, None]], axis=1).astype(np.float32)
    normals = rng.normal(size=(n, 3)).astype(np.float32)
    normals[:10] = 0.0  # zero normal guard
    got = directed_occlusion_gpu(ctx, dsa, normals)
    want = directed_occlusion(dsa, normals)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)


def test_glsl_volume_sampling_matches_numpy(ctx, rng):
    # llvmpipe filters float textures in full precision; hardware with 8-bit filter weights
    # would need about 1e-3 here.
    from aogpu.gpu_evaluate import volume_occlusion_gpu

    vol = aogpu.bake(mesh_path("plant2"), 32, context=ctx)
    pad = 0.1 * (vol.bounds[1] - vol.bounds[0])
    pts = rng.uniform(vol.bounds[0] - pad, vol.bounds[1] + pad, (30_000, 3))
    normals = rng.normal(size=(30_000, 3))
    got = volume_occlusion_gpu(ctx, vol.data, vol.bounds, pts, normals)
    want = vol.occlusion(pts, normals)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    outside = np.any((pts < vol.bounds[0]) | (pts > vol.bounds[1]), axis=1)
    assert outside.sum() > 1000 and np.all(got[outside] == 0.0)
