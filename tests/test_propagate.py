"""The solid-angle propagation (``propagation="solid-angle"``): GPU against its numpy mirror,
and the properties the method rests on."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
import trimesh

import aogpu
from aogpu.bake import check_device
from aogpu.errors import GridError
from aogpu.mesh import load_mesh
from aogpu.options import BakeOptions
from aogpu import propagate as stage
from aogpu.propagate import area_sums
from aogpu.reference import propagate as ref
from aogpu.reference import propagate_tensor as tensor
from aogpu.solid_angle import (ACC_SCALE, FAR, FIXED_SCALE, MAX_TAPS, OCTANT_SR, PART_BYTES, SEED_WORDS, band_weight,
                               level_shapes,
                               tap_table, taps)
from aogpu.voxelize import grid_vertices, upload


def _plate(h=0.5):
    box = trimesh.creation.box((1.0, 0.02, 1.0))
    box.apply_translation((0.0, h, 0.0))
    return box, np.array([[-2.0, -0.5, -2.0], [2.0, h + 2.0, 2.0]])


def _sphere():
    s = trimesh.creation.icosphere(2, 0.5)
    s.apply_translation((0.1, 0.8, -0.05))
    return s, np.array([[-1.3, -0.4, -1.2], [1.4, 2.0, 1.1]])


def _gpu_seeds(ctx, grid, m, two_sided=False) -> np.ndarray:
    """The GPU's seeds (nz, ny, nx, SEED_WORDS) as floats: two's complement words, so int32."""
    gpu = upload(ctx, grid, m, "columns")
    try:
        sums = area_sums(ctx, grid, gpu, two_sided)
        got = np.frombuffer(sums.read(), dtype=np.int32).reshape(grid.shape + (SEED_WORDS,)) / FIXED_SCALE
        sums.release()
    finally:
        gpu.release()
    return got


@pytest.mark.parametrize("case", ["plate", "sphere"])
@pytest.mark.parametrize("two_sided", [False, True])
def test_area_sums_match_reference(ctx, case, two_sided):
    mesh, bounds = _plate() if case == "plate" else _sphere()
    m = load_mesh(mesh)
    grid = BakeOptions(resolution=(14, 11, 13), bounds=bounds.tolist()).grid(m)
    got = _gpu_seeds(ctx, grid, m, two_sided)
    want = tensor.tensor_seeds(grid, grid_vertices(grid, m), m.faces, two_sided)
    assert want[..., 3].sum() > 0
    if case == "sphere":  # its parts face every way: negative words in T's off-diagonal (and a)
        assert (want[..., 8:11] < 0).any() and (two_sided or (want[..., 0:3] < 0).any())
    # Fixed point rounds each (triangle, cell) part by 2^-21; the sphere's cells hold ~10 parts.
    np.testing.assert_allclose(got, want, atol=2e-5)


@pytest.mark.parametrize("case", ["plate", "sphere"])
def test_gpu_matches_reference(ctx, case):
    mesh, bounds = _plate() if case == "plate" else _sphere()
    res = (20, 15, 18)
    gpu = aogpu.bake(mesh, res, bounds=bounds, context=ctx, propagation="solid-angle")
    cpu = aogpu.reference.bake(mesh, res, bounds=bounds, propagation="solid-angle")
    assert gpu.settings["propagation"] == cpu.settings["propagation"] == "solid-angle"
    assert cpu.data[..., 3].max() > 0.1
    np.testing.assert_allclose(gpu.data, cpu.data, atol=1e-4)


@pytest.mark.parametrize("case", ["plate", "sphere"])
def test_both_upsamplings_match_the_reference(ctx, monkeypatch, case):
    """The compositions' two upsamplings, the sampler's (software devices) and the texel
    fetches' (GPUs), each agree with the reference, and with each other to 2e-5, on a
    non-cubic grid with odd sides."""
    import aogpu.propagate as stage

    mesh, bounds = _plate() if case == "plate" else _sphere()
    res = (21, 15, 18)
    cpu = aogpu.reference.bake(mesh, res, bounds=bounds, propagation="solid-angle")
    volumes = []
    for sampled in (True, False):
        monkeypatch.setattr(stage, "sampled_upsampling", lambda _ctx, sampled=sampled: sampled)
        gpu = aogpu.bake(mesh, res, bounds=bounds, context=ctx, propagation="solid-angle")
        np.testing.assert_allclose(gpu.data, cpu.data, atol=1e-4)
        volumes.append(gpu.data)
    np.testing.assert_allclose(volumes[0], volumes[1], rtol=0, atol=2e-5)
    variants = {dict(key[2]).get("SA_SAMPLED") for key in ctx._programs if key[1] == "bake/solid_angle_compose.comp"}
    assert variants >= {0, 1}  # both programs ran


@pytest.mark.parametrize("where", ["inner planes", "grid faces"])
def test_faces_on_cell_planes_are_seeded_once(ctx, where):
    """A box whose faces lie exactly on cell planes, between two cells ("inner planes") or on
    the grid's own faces: each face's area is counted once, on the GPU and in the reference
    (cells are half-open, the last one closed). The inclusive clip counted every face between
    two cells twice: a unit cube at 16^3 seeded 1.5x its area, the plate test's side faces 2x."""
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    bounds = [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]] if where == "inner planes" else [[-0.5] * 3, [0.5] * 3]
    m = load_mesh(box)
    grid = BakeOptions(resolution=(16, 8, 4), bounds=bounds).grid(m)
    corners = grid.to_grid(m.vertices)
    assert np.array_equal(corners, np.round(corners))  # every corner on a cell plane
    # Each axis' two faces, in units of the cell's face across that axis (grid units).
    nx, ny, nz = grid.resolution
    area = 2.0 * np.array([ny * nz, nx * nz, nx * ny]) * (0.25 if where == "inner planes" else 1.0)
    want = tensor.tensor_seeds(grid, grid_vertices(grid, m), m.faces)
    got = _gpu_seeds(ctx, grid, m)
    for seeds in (want, got):
        # S, and T's diagonal (|a_i| for a face along axis i), count each face once; a closed box
        # has no net area.
        np.testing.assert_allclose(seeds[..., 4:7].sum(axis=(0, 1, 2)), area, rtol=1e-5)
        assert seeds[..., 7].sum() == pytest.approx(area.sum(), rel=1e-5)
        assert seeds[..., 3].sum() == pytest.approx(area.sum(), rel=1e-5)
        np.testing.assert_allclose(seeds[..., 0:3].sum(axis=(0, 1, 2)), 0.0, atol=1e-4)
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_triangles_on_the_lattice_are_seeded_exactly(ctx, rng):
    """Triangles with every corner on the grid's lattice (edges along cell edges, faces in cell
    planes, corners on the grid's faces): the seeds' areas and area vectors add up to the
    triangles' own, on the GPU as in the reference, and the two agree cell by cell."""
    corners = rng.integers(0, 9, size=(60, 3, 3)).astype(np.float64)
    corners[:20, :, 1] = corners[:20, :1, 1]          # a third of them in a plane y = k
    vec = 0.5 * np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    keep = np.linalg.norm(vec, axis=1) > 0.0
    corners, vec = corners[keep], vec[keep]
    vertices = corners.reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    m = load_mesh((vertices, faces))
    grid = BakeOptions(resolution=8, bounds=[[0.0] * 3, [8.0] * 3]).grid(m)  # unit cells
    want = tensor.tensor_seeds(grid, grid_vertices(grid, m), m.faces)
    got = _gpu_seeds(ctx, grid, m)
    for seeds in (want, got):
        assert seeds[..., 3].sum() == pytest.approx(np.linalg.norm(vec, axis=1).sum(), rel=1e-5)
        np.testing.assert_allclose(seeds[..., 0:3].sum(axis=(0, 1, 2)), vec.sum(axis=0), rtol=1e-5, atol=1e-3)
    # Fixed point rounds each (triangle, cell) part by 2^-21.
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_clipped_areas_tile_the_triangle(rng):
    """Clipped to every cell it touches, a triangle's parts add up to the whole: its area
    vector and its area (so no cell counts a face twice, as closed coverage does)."""
    tri = rng.uniform(0.0, 4.0, size=(1, 3, 3))
    cells = np.stack(np.meshgrid(*[np.arange(-1, 5)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    vec, area, _ = ref.clip_to_cells(np.repeat(tri, len(cells), axis=0), cells)
    whole = 0.5 * np.cross(tri[0, 1] - tri[0, 0], tri[0, 2] - tri[0, 0])
    np.testing.assert_allclose(vec.sum(axis=0), whole, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(area.sum(), np.linalg.norm(whole), rtol=1e-9)


def test_bands_sum_to_one():
    """The level weights are a partition of unity over distance (the pyramid neither drops
    nor doubles a source): first + middles + top = 1 at every distance."""
    rho = np.linspace(0.0, 200.0, 4001)
    levels = 6
    total = band_weight(rho, "first") + band_weight(rho / 2 ** levels, "top")
    for lvl in range(1, levels):
        total += band_weight(rho / 2 ** lvl, "middle")
    np.testing.assert_allclose(total, 1.0, atol=1e-12)


def test_tap_tables_reach_far_and_skip_self():
    t1, start1 = tap_table(1)
    run = t1[start1[0]:start1[1]]
    assert not np.any(np.all(run == 0, axis=1))
    assert np.abs(run).max() == 3
    t2, start2 = tap_table(2)
    assert len(start2) == 9 and start2[-1] == len(t2)
    assert level_shapes((32, 32, 32))[-1] == (2, 2, 2)


def test_sphere_solid_angle_is_exact_without_shadowing():
    """One closed convex occluder: the facing surface's solid angle, summed, is the sphere's
    solid angle (the sweep's random walk gives 0.006 here at 32^3)."""
    s = trimesh.creation.icosphere(4, 0.5)
    s.apply_translation((0.0, 1.5, 0.0))
    vol = aogpu.reference.bake(s, 24, bounds=[[-2, -0.5, -2], [2, 3.5, 2]], propagation="solid-angle")
    truth = 0.5 ** 2 / 1.5 ** 2  # form factor of a sphere straight above: sin^2(alpha)
    occ = vol.occlusion(np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]]))[0]
    assert abs(occ - truth) < 0.03


def test_bad_propagation_is_refused(ctx):
    box, bounds = _plate()
    with pytest.raises(GridError, match="unknown propagation"):
        aogpu.bake(box, 8, bounds=bounds, context=ctx, propagation="rays")
    with pytest.raises(GridError, match="no swept octants"):
        aogpu.bake(box, 8, bounds=bounds, context=ctx, propagation="solid-angle", keep_octants=True)
    with pytest.raises(GridError, match="unknown propagation"):
        aogpu.reference.bake(box, 8, bounds=bounds, propagation="rays")


@pytest.mark.parametrize("res", [(2, 2, 2), (3, 3, 3), (2, 5, 3), (5, 2, 9)])
def test_tiny_grids_match_reference(ctx, res):
    """Pyramids of one to four levels. With one, level 0 is the top (every source, its own cell
    included); with two, levels 1 and 0 compose over no coarser result. Usual grids take
    neither path."""
    mesh, bounds = _sphere()
    gpu = aogpu.bake(mesh, res, bounds=bounds, context=ctx, propagation="solid-angle")
    cpu = aogpu.reference.bake(mesh, res, bounds=bounds, propagation="solid-angle")
    assert cpu.data[..., 3].max() > 0.01
    np.testing.assert_allclose(gpu.data, cpu.data, atol=1e-4)


def test_scatter_is_deterministic(ctx):
    """The scatter's sums are integer atomics in whatever order the sources run: bit-identical."""
    mesh, bounds = _sphere()
    first, second = (aogpu.bake(mesh, 20, bounds=bounds, context=ctx, propagation="solid-angle").data
                     for _ in range(2))
    assert first[..., 3].max() > 0.1
    np.testing.assert_array_equal(first, second)


def test_the_scatter_ball_lies_within_the_taps(rng):
    """The GPU scatters a source to the receivers within FAR of its centroid (the rest have
    weight 0). Each of those pairs is one the reference gathers over its taps: the sums agree."""
    for ratio in (1, 2):
        table, start = tap_table(ratio)
        pairs = set()  # receiver offsets from ratio * j whose taps hold source j
        for p in range(8 if ratio == 2 else 1):  # ratio 1: every receiver has parity 0
            parity = np.array([p & 1, (p >> 1) & 1, (p >> 2) & 1])
            pairs |= {tuple(parity - ratio * t) for t in table[start[p]:start[p + 1]]}
        span = int(np.ceil(ratio * FAR)) + 1
        grid = np.stack(np.meshgrid(*[np.arange(-span, span + ratio)] * 3, indexing="ij"), -1).reshape(-1, 3)
        for at in rng.random((200, 3)):  # centroids anywhere in the source cell
            rho = np.linalg.norm(at - (grid + 0.5) / ratio, axis=1)
            inside = grid[(rho < FAR) & ((ratio == 2) | np.any(grid != 0, axis=1))]
            assert {tuple(o) for o in inside} <= pairs


def test_fixed_point_sums_cannot_overflow():
    """Every source adds at most OCTANT_SR to a receiver's sum, MAX_TAPS of them per level."""
    longest = max(len(taps(ratio, (p & 1, (p >> 1) & 1, p >> 2))) for ratio in (1, 2) for p in range(8))
    assert longest == MAX_TAPS
    assert MAX_TAPS * OCTANT_SR * ACC_SCALE < 2 ** 32


def test_solid_angle_memory_is_checked_before_baking(ctx):
    """Its level sums (24 u32 per cell) are 3x the sweep's largest buffer: a grid the sweep
    holds within the device's storage-buffer limit is refused for solid-angle, typed, unbaked."""
    box, bounds = _plate()
    m = load_mesh(box)
    n = int(np.ceil((ctx.max_storage_block_size / PART_BYTES) ** (1 / 3))) + 1
    sweep = BakeOptions(resolution=n, bounds=bounds.tolist(), memory_budget="1T")
    check_device(sweep, sweep.grid(m), ctx)
    solid = BakeOptions(resolution=n, bounds=bounds.tolist(), memory_budget="1T", propagation="solid-angle")
    with pytest.raises(GridError, match="storage buffer"):
        check_device(solid, solid.grid(m), ctx)


def test_kept_working_memory_never_carries_one_bake_into_the_next(ctx, shared_meshes):
    """The stage's buffers are the context's between bakes (aogpu.propagate.Working): each bake
    must equal a fresh context's, bit for bit, whatever the last one (another mesh, grid or
    seeding) left in them."""
    plant, teapot = shared_meshes / "plant2.obj", shared_meshes / "teapot.obj"
    settings = [(plant, 24, {}), (teapot, 24, {"two_sided": True}), (plant, (20, 12, 17), {}),
                (teapot, 24, {}), (plant, 24, {})]
    reused = [aogpu.bake(m, r, context=ctx, propagation="solid-angle", **kw) for m, r, kw in settings]
    for (m, r, kw), got in zip(settings, reused):
        with aogpu.Context() as fresh:
            want = aogpu.bake(m, r, context=fresh, propagation="solid-angle", **kw)
        assert got.data.tobytes() == want.data.tobytes()


def _solid_angle_roles(c) -> set:
    return {role for role in c._scratch if role.startswith("solid-angle ")}


def test_working_memory_is_kept_only_while_it_fits(shared_meshes, monkeypatch):
    """Kept for the next bake of the same grid, so the second makes no new working buffers;
    a grid whose working set exceeds KEEP_WORKING_BYTES keeps none and leaves nothing behind."""
    spot = load_mesh(shared_meshes / "spot.obj")
    with aogpu.Context() as c:
        first = aogpu.bake(spot, 16, context=c, propagation="solid-angle")
        kept = {role: resource for role, (_, resource) in c._scratch.items() if role.startswith("solid-angle ")}
        assert {"solid-angle sums", "solid-angle part 0", "solid-angle part 1"} <= set(kept)
        again = aogpu.bake(spot, 16, context=c, propagation="solid-angle")
        assert again.data.tobytes() == first.data.tobytes()
        assert all(c._scratch[role][1] is resource for role, resource in kept.items())
    with aogpu.Context() as c:
        monkeypatch.setattr(stage, "KEEP_WORKING_BYTES", 0)
        made = []
        real_buffer = c.gl.buffer
        monkeypatch.setattr(c.gl, "buffer", lambda *a, **kw: made.append(real_buffer(*a, **kw)) or made[-1])
        small = aogpu.bake(spot, 16, context=c, propagation="solid-angle")
        assert small.data.tobytes() == first.data.tobytes()
        assert not _solid_angle_roles(c)
        uploads = {id(b) for _, upload in c._kept.values() for b in upload.buffers.values()}  # a mesh's, kept
        assert made and all(isinstance(b.mglo, moderngl.InvalidObject) for b in made if id(b) not in uploads)
