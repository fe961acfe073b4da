"""``composition="visibility-finer-own"`` on the GPU: each cell's own surface, exactly, in the
seeds pass (``solid_angle_own.glsl``, :class:`aogpu.propagate.OwnCell`) against its numpy
mirror :func:`aogpu.reference.own_cell.own_cell_sums`, and the whole bake against
:func:`aogpu.reference.bake`."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import aogpu
from aogpu import propagate as stage
from aogpu.errors import GridError
from aogpu.mesh import load_mesh
from aogpu.options import BakeOptions
from aogpu.reference.own_cell import own_cell_sums
from aogpu.solid_angle import MAX_TAPS, OCTANT_SR, VISIBILITY_ACC_SCALE
from aogpu.voxelize import grid_vertices, upload

from test_propagate import _plate, _sphere
from test_visibility_gpu import assert_matches

OWN = {"propagation": "solid-angle", "composition": "visibility-finer-own"}


def _gpu_own(ctx, mesh, res, bounds, two_sided=False):
    """The volume grid's part buffer after the seeds pass: F (cells, 8), B (cells, 8), D
    (cells, 3) as floats, the reach mask, and the grid and mesh."""
    m = load_mesh(mesh)
    grid = BakeOptions(resolution=res, bounds=np.asarray(bounds).tolist()).grid(m)
    gpu = upload(ctx, grid, m, "columns")
    working = stage.Working(ctx, grid, keep=False)
    try:
        own = stage.own_cell_target(grid, working)
        stage.area_sums(ctx, grid, gpu, two_sided, working, own)
        words = np.frombuffer(own.part.read(), dtype=np.uint32).reshape(grid.n_cells, 24)
        reach = np.frombuffer(own.reach.read(), dtype=np.uint32).reshape(own.blocks[::-1])
    finally:
        working.release()
        gpu.release()
    facing = words[:, :16] / VISIBILITY_ACC_SCALE
    low = words[:, 16:19].view(np.int32).astype(np.int64)   # D: high * 2^32 + the signed low word
    high = words[:, 20:23].view(np.int32).astype(np.int64)
    return facing[:, :8], facing[:, 8:], (high * 2**32 + low) / 2**32, reach, grid, m


@pytest.mark.parametrize("case, two_sided", [("plate", False), ("sphere", False), ("sphere", True)])
def test_own_cell_sums_match_the_reference(ctx, case, two_sided):
    mesh, bounds = _plate() if case == "plate" else _sphere()
    front, back, direction, reach, grid, m = _gpu_own(ctx, mesh, (20, 15, 18), bounds, two_sided)
    want = own_cell_sums(grid, grid_vertices(grid, m), m.faces, two_sided)
    assert want[:, :8].max() > 0.5 and (want[:, :8].sum(axis=1) > 0).sum() > 30
    np.testing.assert_allclose(front, want[:, :8], atol=3e-5)
    np.testing.assert_allclose(direction, want[:, 16:19], atol=1e-5)
    assert back.max() == 0.0  # front faces only
    # Every cell with own sums is in a block the cap passes and the last composition read.
    cells = np.argwhere(want[:, :8].sum(axis=1).reshape(grid.shape) > 0)
    assert np.all(reach[tuple((cells // 4).T)] & 2)


@pytest.mark.parametrize("two_sided", [False, True])
def test_lattice_triangles_through_cell_centres_match_the_reference(ctx, two_sided):
    # Corners on a half-cell lattice put cell centres in triangles' planes and on the octant
    # planes. There the part is seen edge on: nothing on either side. (A sign taken per octant
    # piece from the fan's rounding noise once gave the reference up to 1.57 sr in F there.)
    rng = np.random.default_rng(7)
    corners = rng.integers(0, 9, size=(200, 3, 3)) * 0.5
    corners = np.concatenate([corners, [[[0.5, 0.5, 3.0], [0.0, 0.0, 1.0], [1.0, 1.0, 2.0]]]])  # centre (0.5, 0.5, 2.5) in its plane
    mesh = trimesh.Trimesh(corners.reshape(-1, 3), np.arange(len(corners) * 3).reshape(-1, 3), process=False)
    front, back, direction, _, grid, m = _gpu_own(ctx, mesh, (4, 4, 4), [[0.0, 0.0, 0.0], [4.0, 4.0, 4.0]], two_sided)
    want = own_cell_sums(grid, grid_vertices(grid, m), m.faces, two_sided)
    assert want[:, :8].max() > 0.5 and np.all(np.isfinite(want))
    np.testing.assert_allclose(front, want[:, :8], atol=3e-5)
    np.testing.assert_allclose(direction, want[:, 16:19], atol=1e-5)
    assert back.max() == 0.0


def test_an_own_cell_saturates_at_an_octant_as_the_reference_clamps(ctx):
    # Three copies of a square just above a cell's centre: each nearly fills the 4 upper
    # octants, 3x OCTANT_SR in sum; both clamp each octant to OCTANT_SR (and the fixed-point
    # words can hold the bound of tests/test_visibility_gpu.py with it).
    v = np.array([[-0.2, -0.2, 0.01], [0.2, -0.2, 0.01], [0.2, 0.2, 0.01], [-0.2, 0.2, 0.01]])
    square = [[0, 2, 1], [0, 3, 2]]  # wound to face -z, toward the centre below
    mesh = trimesh.Trimesh(np.tile(v, (3, 1)), np.concatenate([np.array(square) + 4 * k for k in range(3)]),
                           process=False)
    front, _, _, _, grid, m = _gpu_own(ctx, mesh, (3, 3, 3), [[-0.6, -0.6, -0.6], [0.6, 0.6, 0.6]])
    want = own_cell_sums(grid, grid_vertices(grid, m), m.faces)
    centre = 13  # the middle cell of 3 x 3 x 3
    np.testing.assert_array_equal(want[centre, 4:8], OCTANT_SR)
    np.testing.assert_array_equal(front[centre, 4:8] * VISIBILITY_ACC_SCALE,
                                  np.floor(OCTANT_SR * VISIBILITY_ACC_SCALE + 0.5))
    assert (3 * MAX_TAPS + 1) * OCTANT_SR * VISIBILITY_ACC_SCALE < 2 ** 32


@pytest.mark.parametrize("case", ["plate", "sphere"])
def test_gpu_matches_reference(ctx, case):
    mesh, bounds = _plate() if case == "plate" else _sphere()
    gpu = aogpu.bake(mesh, (20, 15, 18), bounds=bounds, context=ctx, **OWN)
    cpu = aogpu.reference.bake(mesh, (20, 15, 18), bounds=bounds, **OWN)
    assert gpu.settings["composition"] == cpu.settings["composition"] == "visibility-finer-own"
    assert_matches(gpu.data, cpu.data)
    # The own cells change the volume: the test can tell the compositions apart.
    plain = aogpu.bake(mesh, (20, 15, 18), bounds=bounds, context=ctx, propagation="solid-angle",
                       composition="visibility-finer")
    assert np.abs(plain.data - gpu.data).max() > 0.02


def test_two_sided_matches_reference(ctx):
    mesh, bounds = _sphere()
    gpu = aogpu.bake(mesh, 12, bounds=bounds, context=ctx, two_sided=True, **OWN)
    cpu = aogpu.reference.bake(mesh, 12, bounds=bounds, two_sided=True, **OWN)
    assert cpu.data[..., 3].max() > 0.3
    assert_matches(gpu.data, cpu.data)


def test_deterministic_and_kept_memory_starts_clean(ctx):
    mesh, bounds = _sphere()
    # A bake of the other visibility composition first leaves the shared buffers dirty.
    aogpu.bake(mesh, 16, bounds=bounds, context=ctx, propagation="solid-angle", composition="visibility-finer")
    first, second = (aogpu.bake(mesh, 16, bounds=bounds, context=ctx, **OWN).data for _ in range(2))
    fresh = aogpu.Context()
    try:
        clean = aogpu.bake(mesh, 16, bounds=bounds, context=fresh, **OWN).data
    finally:
        fresh.release()
    assert first[..., 3].max() > 0.1
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, clean)


def test_the_stage_refuses_a_missing_or_needless_target(ctx):
    mesh, bounds = _sphere()
    m = load_mesh(mesh)
    grid = BakeOptions(resolution=8, bounds=bounds.tolist()).grid(m)
    gpu = upload(ctx, grid, m, "columns")
    working = stage.Working(ctx, grid, keep=False)
    try:
        sums = stage.area_sums(ctx, grid, gpu, working=working)
        with pytest.raises(ValueError, match="needs the own cells' sums"):
            stage.propagate_sums(ctx, grid, sums, working, "visibility-finer-own")
        with pytest.raises(ValueError, match="takes no own cells' sums"):
            stage.propagate_sums(ctx, grid, sums, working, "visibility-finer", stage.own_cell_target(grid, working))
    finally:
        working.release()
        gpu.release()


def test_the_options_refuse_it_without_the_solid_angle():
    # (The CLI's exit 2: tests/test_visibility_gpu.py::test_cli_composition.)
    with pytest.raises(GridError, match="propagation='solid-angle'"):
        BakeOptions(resolution=8, composition="visibility-finer-own").validate()
