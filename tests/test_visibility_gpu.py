"""``composition="visibility-finer"`` on the GPU (``propagation="solid-angle"``,
:func:`aogpu.propagate._compose_visibility`) against its numpy mirror,
:func:`aogpu.reference.propagate_visibility.propagate_visibility` with ``receivers="finer"``."""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
from aogpu.errors import GridError
from aogpu.mesh import load_mesh
from aogpu.options import BakeOptions
from aogpu import propagate as stage
from aogpu.reference import propagate_visibility as vis
from aogpu.reference.propagate_tensor import tensor_seeds
from aogpu.solid_angle import (FAR, MAX_TAPS, OCTANT_SR, VISIBILITY_ACC_SCALE, kernel_cells, level_shapes,
                               receiver_grid, taps, zones)
from aogpu.voxelize import grid_vertices, upload

from test_cli import run
from test_propagate import _plate, _sphere

VISIBILITY = {"propagation": "solid-angle", "composition": "visibility-finer"}


def assert_matches(gpu: np.ndarray, cpu: np.ndarray) -> None:
    """The volumes agree to 1e-4 but at the few texels where a source lies on a cap's edge:
    inside it the nearer zones hide their fullness of it, outside nothing, so float32 and
    float64 can fall either side (measured: one or two texels of a few thousand, by up to
    1.3e-3 in W; BENCHMARKS.md, "Stop 27")."""
    diff = np.abs(gpu - cpu).max(axis=-1)
    assert (diff > 1e-4).mean() <= 1e-3, np.sort(diff.ravel())[-10:]
    assert diff.max() <= 3e-3, diff.max()


def _both(ctx, mesh, res, bounds, **kwargs):
    gpu = aogpu.bake(mesh, res, bounds=bounds, context=ctx, **VISIBILITY, **kwargs)
    cpu = aogpu.reference.bake(mesh, res, bounds=bounds, **VISIBILITY, **kwargs)
    return gpu, cpu


@pytest.mark.parametrize("case", ["plate", "sphere"])
def test_gpu_matches_reference(ctx, case):
    # A non-cubic grid of five levels: the volume's grid and two above it receive, so every
    # cap pass (the volume's grid, the one above it from the volume's sums, the next from a
    # total) and the reach mask run.
    mesh, bounds = _plate() if case == "plate" else _sphere()
    res = (20, 15, 18)
    assert receiver_grid(len(level_shapes(res[::-1])) - 1) == 2
    gpu, cpu = _both(ctx, mesh, res, bounds)
    assert gpu.settings["composition"] == cpu.settings["composition"] == "visibility-finer"
    assert cpu.data[..., 3].max() > 0.3
    assert_matches(gpu.data, cpu.data)
    # Not the bands': the test can tell the compositions apart.
    bands = aogpu.bake(mesh, res, bounds=bounds, context=ctx, propagation="solid-angle")
    assert np.abs(bands.data - gpu.data).max() > 1e-2


def test_two_sided_matches_reference(ctx):
    mesh, bounds = _sphere()
    gpu, cpu = _both(ctx, mesh, (17, 14, 12), bounds, two_sided=True)
    assert cpu.data[..., 3].max() > 0.3
    assert_matches(gpu.data, cpu.data)


@pytest.mark.parametrize("sampled", [True, False])
def test_both_upsamplings_match_the_reference(ctx, monkeypatch, sampled):
    monkeypatch.setattr(stage, "sampled_upsampling", lambda _ctx: sampled)
    mesh, bounds = _sphere()
    gpu, cpu = _both(ctx, mesh, (21, 15, 18), bounds)
    assert_matches(gpu.data, cpu.data)


@pytest.mark.parametrize("res", [(2, 2, 2), (3, 3, 3), (2, 5, 3), (5, 2, 9), (9, 6, 7)])
def test_tiny_grids_match_reference(ctx, res):
    """One level (one zone, every source, its own cell included) to four: the top level on the
    volume's grid (no reach mask) or on the grid above it."""
    mesh, bounds = _sphere()
    gpu, cpu = _both(ctx, mesh, res, bounds)
    assert cpu.data[..., 3].max() > 0.01
    assert_matches(gpu.data, cpu.data)


def test_deterministic(ctx):
    mesh, bounds = _sphere()
    first, second = (aogpu.bake(mesh, 20, bounds=bounds, context=ctx, **VISIBILITY).data for _ in range(2))
    assert first[..., 3].max() > 0.1
    np.testing.assert_array_equal(first, second)


def test_the_pool_carries_the_second_moments(ctx):
    """The pool's fourth vec4's w: the trace, in the kernels' unit, of the reference's per-axis
    second moments (:func:`~aogpu.reference.propagate_visibility.pool_second_moments`)."""
    mesh, bounds = _sphere()
    m = load_mesh(mesh)
    grid = BakeOptions(resolution=(14, 11, 13), bounds=bounds.tolist()).grid(m)
    gpu = upload(ctx, grid, m, "columns")
    working = stage.Working(ctx, grid, keep=False)
    try:
        sums = stage.area_sums(ctx, grid, gpu, working=working)
        levels, _ = stage.pyramid(ctx, grid, sums, working)
        got = [np.frombuffer(buf.read(), dtype=np.float32).reshape(shape + (4, 4))
               for buf, shape in zip(levels[1:], level_shapes(grid.shape)[1:])]
    finally:
        working.release()
        gpu.release()
    seeds = vis.second_moment_seeds(tensor_seeds(grid, grid_vertices(grid, m), m.faces))
    want = [seeds]
    for _ in got:
        want.append(vis.pool_second_moments(want[-1]))
    cell = kernel_cells(grid.cell_size)  # the kernels' unit of length, the pool's too
    for lvl, (g, w) in enumerate(zip(got, want[1:]), start=1):
        trace = (w[..., vis._SECOND] * (cell * 2 ** lvl) ** 2).sum(axis=-1)
        assert trace.max() > 0
        np.testing.assert_allclose(g[..., 3, 3], trace, rtol=1e-4, atol=1e-5 * trace.max())


def test_fixed_point_sums_cannot_overflow():
    """The volume's grid sums levels 0, 1 and 2 (receivers up to 4x finer than the sources),
    each source at most OCTANT_SR, MAX_TAPS of them per level and receiver."""
    longest = max(len(taps(ratio, (p & 3, (p >> 2) & 3, p >> 4), FAR)) for ratio in (1, 2, 4) for p in range(64))
    assert longest <= MAX_TAPS
    assert [lvl for lvl in range(8) if receiver_grid(lvl) == 0] == [0, 1, 2]
    assert 3 * MAX_TAPS * OCTANT_SR * VISIBILITY_ACC_SCALE < 2 ** 32


def test_every_level_s_fades_are_scattered_once():
    for top in range(6):
        parts = [part for zone in zones(top) for part in zone]
        assert len(parts) == len(set(parts)) == (1 if top == 0 else 2 * (top + 1))


@pytest.mark.parametrize("kwargs, words", [
    ({"composition": "visibility-finer"}, "propagation='solid-angle'"),
    ({"propagation": "solid-angle", "composition": "visibility"}, "unknown composition"),
    ({"propagation": "solid-angle", "composition": "zones"}, "unknown composition"),
])
def test_bad_compositions_fail_cleanly(ctx, kwargs, words):
    mesh, bounds = _sphere()
    with pytest.raises(GridError, match=words):
        aogpu.bake(mesh, 8, bounds=bounds, context=ctx, **kwargs)
    with pytest.raises(GridError, match=words):
        BakeOptions(**kwargs)


def test_the_reference_refuses_two_compositions():
    mesh, bounds = _sphere()
    opts = BakeOptions(resolution=8, bounds=bounds.tolist(), **VISIBILITY)
    with pytest.raises(GridError, match="contradicts"):
        aogpu.reference.bake(mesh, opts, composition="zones")


@pytest.mark.parametrize("composition", ["visibility-finer", "visibility-finer-own"])
def test_cli_composition(tmp_path, composition):
    mesh, _ = _sphere()
    path = tmp_path / "sphere.obj"
    mesh.export(path)
    out = tmp_path / "v.npz"
    bad = run("bake", path, "-r", "12", "--composition", composition, "-o", out)
    assert bad.returncode == 2 and not out.exists()
    assert len(bad.stderr.strip().splitlines()) == 1 and "propagation" in bad.stderr
    good = run("bake", path, "-r", "12", "--propagation", "solid-angle", "--composition", composition, "-o", out)
    assert good.returncode == 0, good.stderr
    vol = aogpu.load(out)
    assert vol.settings["composition"] == composition and vol.data[..., 3].max() > 0.1


def test_kept_working_memory_never_carries_one_bake_into_the_next(ctx, shared_meshes):
    """Both compositions keep their buffers on the context between bakes and share the largest
    (aogpu.propagate.Working): each bake must equal a fresh context's, bit for bit, whatever
    the last one (the other composition, another mesh, grid or seeding) left in them."""
    plant, teapot = shared_meshes / "plant2.obj", shared_meshes / "teapot.obj"
    settings = [(plant, 24, VISIBILITY), (teapot, 24, {"propagation": "solid-angle"}),
                (teapot, 24, {**VISIBILITY, "two_sided": True}), (plant, (20, 12, 17), VISIBILITY),
                (plant, 24, VISIBILITY), (plant, 24, {"propagation": "solid-angle"})]
    reused = [aogpu.bake(m, r, context=ctx, **kw) for m, r, kw in settings]
    for (m, r, kw), got in zip(settings, reused):
        with aogpu.Context() as fresh:
            want = aogpu.bake(m, r, context=fresh, **kw)
        assert got.data.tobytes() == want.data.tobytes()
    assert "solid-angle visibility cap 0" in ctx._scratch
