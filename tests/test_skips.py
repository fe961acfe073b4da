"""Work the scene doesn't need is skipped, and skipping never changes a result."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import aogpu
from aogpu import CellSize, GridError, Longest
from aogpu.options import BakeOptions
from aogpu.grid import fitted_grid
from aogpu.mesh import load_mesh
from conftest import mesh_path


def test_longest_axis_gives_cubic_cells_shaped_like_the_box():
    g = fitted_grid(np.array([[0, 0, 0], [10, 2, 5.0]]), Longest(40))
    assert g.resolution == (40, 8, 20)
    np.testing.assert_allclose(g.cell_size, 0.25)
    np.testing.assert_allclose(g.bounds, [[0, 0, 0], [10, 2, 5]])


def test_cell_size_grows_the_box_symmetrically_to_whole_cells():
    g = fitted_grid(np.array([[0, 0, 0], [1.0, 0.3, 0.55]]), CellSize(0.2))
    assert g.resolution == (5, 2, 3)
    np.testing.assert_allclose(g.cell_size, 0.2)
    np.testing.assert_allclose((g.bounds[0] + g.bounds[1]) / 2, [0.5, 0.15, 0.275])
    assert np.all(g.bounds[0] <= [0, 0, 0]) and np.all(g.bounds[1] >= [1.0, 0.3, 0.55])


@pytest.mark.parametrize("spec,pattern", [(CellSize(0), "cell size"), (CellSize(float("nan")), "cell size"),
                                          (Longest(0), "at least 1"), (CellSize(1e-9), "above the largest")])
def test_bad_fitted_grids(spec, pattern):
    with pytest.raises(GridError, match=pattern):
        fitted_grid(np.array([[0, 0, 0], [1, 1, 1.0]]), spec)


def test_flat_object_gets_a_flat_grid_and_the_same_occlusion(ctx):
    plate = trimesh.creation.box(extents=(4.0, 0.05, 4.0))
    cube = aogpu.bake(plate, 32, context=ctx)
    flat = aogpu.bake(plate, Longest(32), context=ctx)
    assert flat.resolution[1] < 32 and flat.resolution[0] == 32
    assert np.prod(flat.resolution) < 0.8 * 32 ** 3
    # Same physical sampling below the plate: compare occlusion a quarter unit beneath it.
    pts = np.stack(np.meshgrid(np.linspace(-1.5, 1.5, 7), [-0.4], np.linspace(-1.5, 1.5, 7)), -1).reshape(-1, 3)
    up = np.tile([0, 1.0, 0], (len(pts), 1))
    a, b = cube.occlusion(pts, up), flat.occlusion(pts, up)
    assert a.min() > 0.1 and np.abs(a - b).max() < 0.15


def test_cache_returns_the_same_volume_without_baking(ctx, tmp_path):
    cache = aogpu.BakeCache(max_items=2)
    first = aogpu.bake(mesh_path("spot"), 16, cache=cache, context=ctx)
    again = aogpu.bake(mesh_path("spot"), 16, cache=cache, context=ctx)
    assert cache.hits == 1 and cache.misses == 1 and set(again.timings) == {"cache_hit"}
    np.testing.assert_array_equal(first.data, again.data)
    again.data[:] = 0  # editing a returned volume must not poison the cache
    np.testing.assert_array_equal(aogpu.bake(mesh_path("spot"), 16, cache=cache, context=ctx).data, first.data)
    # Any setting that changes the result misses.
    for kwargs in ({"two_sided": True}, {"combine": "average"}, {"eps": 0.4}):
        aogpu.bake(mesh_path("spot"), 16, cache=cache, context=ctx, **kwargs)
    assert cache.hits == 2 and cache.misses == 4
    # A changed mesh misses too.
    m = load_mesh(mesh_path("spot"))
    moved = load_mesh((m.vertices + [0, 0, 1e-3], m.faces))
    aogpu.bake(moved, 16, cache=cache, context=ctx)
    assert cache.misses == 5


def test_disk_cache_survives_a_new_cache_object(ctx, tmp_path):
    a = aogpu.bake(mesh_path("teapot"), 12, cache=aogpu.BakeCache(directory=tmp_path), context=ctx)
    fresh = aogpu.BakeCache(directory=tmp_path)
    b = aogpu.bake(mesh_path("teapot"), 12, cache=fresh, context=ctx)
    assert fresh.hits == 1
    np.testing.assert_array_equal(a.data, b.data)
    (entry,) = tmp_path.glob("*.npz")
    entry.write_bytes(b"garbage")  # a damaged entry is baked again, not an error
    c = aogpu.bake(mesh_path("teapot"), 12, cache=aogpu.BakeCache(directory=tmp_path), context=ctx)
    np.testing.assert_array_equal(a.data, c.data)


def test_empty_grid_region_is_skipped_with_identical_results(ctx):
    # Explicit bounds much larger than the mesh: most of the grid is upstream empty space.
    path = mesh_path("spot")
    box = load_mesh(path).bounds
    big = [box[0] - 3.0, box[1] + 3.0]
    a = aogpu.bake(path, 40, bounds=big, skip_empty=True, keep_octants=True, context=ctx)
    b = aogpu.bake(path, 40, bounds=big, skip_empty=False, keep_octants=True, context=ctx)
    np.testing.assert_array_equal(a.octants, b.octants)
    np.testing.assert_array_equal(a.data, b.data)


def test_mesh_outside_explicit_bounds_bakes_an_empty_volume(ctx):
    vol = aogpu.bake(trimesh.creation.box(), 8, bounds=[[5, 5, 5], [6, 6, 6]], context=ctx)
    np.testing.assert_array_equal(vol.data, 0.0)
