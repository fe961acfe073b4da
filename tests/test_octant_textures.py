"""The octant textures (aogpu/gl/octants.py): layout, round trips, clearing and the context's
reusable working textures, which a bake must never let one bake's values leak into the next."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

import aogpu
from aogpu.gl.octants import (clear_texture, octant_layout, octant_texture, read_octants,
                              scratch_octant_texture, upload_octants)

# Each shortest axis once: z (and a tie), x, y.
SHAPES = [(5, 7, 3), (4, 4, 4), (3, 7, 5), (7, 3, 5)]


@pytest.mark.parametrize("res", SHAPES)
def test_layout_round_trip_without_a_gpu(res):
    layout = octant_layout(res)
    assert layout.axis == min((2, 1, 0), key=lambda a: res[a])
    assert layout.size[layout.axis] == 8 * res[layout.axis]
    nx, ny, nz = res
    values = np.arange(8 * nx * ny * nz, dtype=np.float32).reshape(8, nz, ny, nx)
    texels = layout.texels(values)
    assert texels.flags.c_contiguous and texels.size == values.size
    # Texel (x, y, z) + o * step of a (W, H, D) texture holds octant o's cell (x, y, z).
    w, h, _ = layout.size
    flat = texels.reshape(-1)
    for o, (x, y, z) in [(0, (0, 0, 0)), (3, (nx - 1, 1, nz - 1)), (7, (1, ny - 1, 2))]:
        tx, ty, tz = np.add((x, y, z), np.multiply(o, layout.step))
        assert flat[(tz * h + ty) * w + tx] == values[o, z, y, x]
    np.testing.assert_array_equal(layout.octants(flat), values)


@pytest.mark.parametrize("res", SHAPES)
def test_upload_and_read_back(ctx, rng, res):
    nx, ny, nz = res
    values = rng.uniform(0, 1, (8, nz, ny, nx)).astype(np.float32)
    for dtype in ("f4", "u4"):
        tex = upload_octants(ctx, res, values, dtype)
        try:
            assert read_octants(tex, res).tobytes() == values.tobytes()
        finally:
            tex.release()


def test_clear_with_and_without_gl_clear_tex_image(ctx, monkeypatch):
    res = (6, 5, 4)
    ones = np.ones((8, 4, 5, 6), np.float32)
    for dtype in ("f4", "u4", "i4"):  # swept values, seeds' bits, the distance's packed cells
        tex = upload_octants(ctx, res, ones, dtype)
        try:
            clear_texture(ctx, tex)
            assert not read_octants(tex, res).any()
            tex.write(octant_layout(res).texels(ones).tobytes())
            monkeypatch.setattr(ctx, "gl_function", lambda name: 0)  # a window's context
            clear_texture(ctx, tex)
            assert not read_octants(tex, res).any()
            monkeypatch.undo()
        finally:
            tex.release()
    assert ctx.gl_function("glClearTexImage") != 0  # EGL or OSMesa names it


def test_clear_to_a_word_with_and_without_gl_clear_tex_image(ctx, monkeypatch):
    # The distance propagation's packed cells start at -1 (none) for the cells it skips.
    res = (6, 5, 4)
    tex = upload_octants(ctx, res, np.ones((8, 4, 5, 6), np.float32), "i4")
    try:
        for window in (False, True):
            if window:
                monkeypatch.setattr(ctx, "gl_function", lambda name: 0)
            tex.write(np.zeros(int(np.prod(tex.size)), np.int32).tobytes())
            clear_texture(ctx, tex, -1)
            assert np.all(read_octants(tex, res, np.int32) == -1)
            clear_texture(ctx, tex, 0x12345678)
            assert np.all(read_octants(tex, res, np.int32) == 0x12345678)
    finally:
        tex.release()


def test_scratch_is_reused_per_size_and_released_with_the_context():
    def released(texture):
        return isinstance(texture.mglo, moderngl.InvalidObject)

    with aogpu.Context() as c:
        a = scratch_octant_texture(c, "role", (8, 8, 8), "f4")
        assert scratch_octant_texture(c, "role", (8, 8, 8), "f4", clear=False) is a
        other = scratch_octant_texture(c, "other", (8, 8, 8), "f4")
        assert other is not a and not released(a)
        b = scratch_octant_texture(c, "role", (8, 8, 9), "f4")  # another size replaces it
        assert b is not a and released(a) and not released(other)
        u = scratch_octant_texture(c, "role", (8, 8, 9), "u4")  # and another type
        assert u is not b and released(b)
    assert released(u) and released(other)


def test_new_octant_texture_refuses_unknown_dtypes(ctx):
    with pytest.raises(ValueError, match="one of"):
        octant_texture(ctx, (2, 2, 2), "f2")


def test_a_bake_never_sees_the_last_bakes_values(ctx, shared_meshes):
    """The bake's swept texture is the context's, reused: cells the next bake skips must read
    0 again, whatever the last bake (another mesh, resolution, options) left there."""
    plant, teapot = shared_meshes / "plant2.obj", shared_meshes / "teapot.obj"
    settings = [(plant, 32, {}), (teapot, 32, {"combine": "willmott", "exclude_self": False}),
                (plant, (40, 24, 33), {}), (teapot, 32, {"skip_empty": False}), (plant, 32, {})]
    reused = [aogpu.bake(m, r, context=ctx, keep_octants=True, **kw) for m, r, kw in settings]
    for (m, r, kw), got in zip(settings, reused):
        with aogpu.Context() as fresh:
            want = aogpu.bake(m, r, context=fresh, keep_octants=True, **kw)
        assert got.data.tobytes() == want.data.tobytes()
        assert got.octants.tobytes() == want.octants.tobytes()
