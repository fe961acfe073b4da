"""Incremental re-bake after a local edit equals a full bake of the edited mesh, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import aogpu
from aogpu import MeshError
from aogpu.incremental import LiveBake
from conftest import mesh_path


def local_edit(vertices: np.ndarray, center_index: int, radius: float, shift) -> np.ndarray:
    v = vertices.copy()
    near = np.linalg.norm(v - v[center_index], axis=1) < radius
    v[near] += np.asarray(shift)
    return v


def assert_same_as_full_bake(ctx, live: LiveBake, vertices, faces):
    got = live.volume(keep_octants=True)
    # The same options on the live bake's fixed grid.
    want = aogpu.bake((vertices, faces), live.options, resolution=live.grid.resolution, bounds=live.grid.bounds,
                      keep_octants=True, context=ctx)
    np.testing.assert_array_equal(got.octants, want.octants)
    np.testing.assert_array_equal(got.data, want.data)


@pytest.mark.parametrize("resolution,two_sided,combine", [(32, False, "willmott"), ((24, 31, 17), True, "average")])
def test_sequence_of_edits(ctx, resolution, two_sided, combine):
    mesh = aogpu.load_mesh(mesh_path("spot"))
    live = LiveBake(mesh, resolution, two_sided=two_sided, combine=combine, context=ctx)
    assert_same_as_full_bake(ctx, live, mesh.vertices, mesh.faces)
    v = mesh.vertices
    for i, (center, shift) in enumerate([(100, (0, 0.05, 0)), (2000, (0.1, 0, -0.05)), (100, (0, -0.05, 0))]):
        v = local_edit(v, center, 0.1, shift)
        t = live.update(v)
        assert 0 < t["dirty_cells"] < 0.2 * np.prod(live.grid.resolution)
        assert_same_as_full_bake(ctx, live, v, mesh.faces)
    live.release()


def test_edit_that_moves_geometry_into_empty_space_and_out_of_the_grid(ctx):
    mesh = aogpu.load_mesh(mesh_path("teapot"))
    live = LiveBake(mesh, 24, context=ctx)
    lo, hi = live.grid.bounds
    v = mesh.vertices.copy()
    spout = np.argmax(v[:, 0])
    v = local_edit(v, spout, 0.6, (1.5, 0.8, 0.0))  # out toward (and past) the box's +x side
    live.update(v)
    assert v[:, 0].max() > hi[0]
    assert_same_as_full_bake(ctx, live, v, mesh.faces)


def test_no_op_update_and_bad_input(ctx):
    mesh = aogpu.load_mesh(mesh_path("plant2"))
    live = LiveBake(mesh, 16, context=ctx)
    before = live.volume().data
    assert live.update(mesh.vertices.copy())["dirty_cells"] == 0
    np.testing.assert_array_equal(live.volume().data, before)
    with pytest.raises(MeshError, match="keeps the vertex count"):
        live.update(mesh.vertices[:-1])
    bad = mesh.vertices.copy()
    bad[0] = np.nan
    with pytest.raises(MeshError, match="NaN"):
        live.update(bad)
    np.testing.assert_array_equal(live.volume().data, before)  # a refused update changes nothing
