"""Context creation: backend choice, OSMesa fallback and the error when nothing works."""

from __future__ import annotations

import ctypes.util

import numpy as np
import pytest
import trimesh

import aogpu
from aogpu import Context, ContextError, bake, load_mesh
from aogpu.gl import context as context_module
from aogpu.render.figure import View, standard_scene
from aogpu.render.renderer import Renderer

from conftest import mesh_path


def test_default_context_is_gl43_or_newer(ctx):
    major, minor = (int(x) for x in ctx.version.split()[0].split(".")[:2])
    assert (major, minor) >= (4, 3)
    assert ctx.backend in ("egl", "osmesa")
    assert ctx.renderer and ctx.max_3d_texture_size >= 256
    assert "GL_MAX_COMPUTE_WORK_GROUP_SIZE" in ctx.limits()


def test_programs_are_compiled_once_per_defines(ctx):
    a = ctx.compute("bake/encode.comp")
    assert ctx.compute("bake/encode.comp") is a
    b = ctx.compute("bake/sweep_rows.comp", {"AO_COMBINE": 1})
    assert ctx.compute("bake/sweep_rows.comp", {"AO_COMBINE": 1}) is b
    assert ctx.compute("bake/sweep_rows.comp", {"AO_COMBINE": 0}) is not b


def test_environment_variable_picks_the_backend(monkeypatch):
    monkeypatch.setenv("AOGPU_BACKEND", "egl")
    with Context() as c:
        assert c.backend == "egl"
    monkeypatch.setenv("AOGPU_BACKEND", "metal")
    with pytest.raises(ContextError, match="unknown GL backend 'metal'.*AOGPU_BACKEND"):
        Context()


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="libosmesa6 not installed")
def test_osmesa_backend_bakes_like_egl(ctx):
    sphere = trimesh.creation.icosphere()
    egl = aogpu.bake(sphere, 12, context=ctx)      # the EGL context current, as EGL sees it
    with Context("osmesa") as c:
        assert c.backend == "osmesa"
        vol = aogpu.bake(sphere, 12, context=c)
    np.testing.assert_allclose(vol.data, egl.data, atol=1e-6)
    # And EGL works again after OSMesa held Mesa's GL dispatch: without the unbind in
    # Context.make_current this bake failed ("cannot create buffer", or a 3D texture limit
    # of 0) whenever nothing else had been made current in between, i.e. in some test orders.
    np.testing.assert_array_equal(aogpu.bake(sphere, 12, context=ctx).data, egl.data)


def test_error_lists_what_was_tried(monkeypatch):
    def fail(name):
        raise RuntimeError(f"no {name} display")
    monkeypatch.delenv("AOGPU_BACKEND", raising=False)
    monkeypatch.setattr(context_module, "_create", fail)
    with pytest.raises(ContextError) as info:
        Context()
    msg = str(info.value)
    assert "egl: no egl display" in msg and "osmesa: no osmesa display" in msg
    assert "libegl1" in msg and "libosmesa6" in msg and "4.3" in msg


def test_hardware_path_adds_gpu_timer_figures(ctx, monkeypatch):
    # llvmpipe's timer values are meaningless, so only the plumbing is checked here: on a
    # hardware device each stage also reports its GL timer-query time as gpu_<stage>.
    monkeypatch.setattr(type(ctx), "is_software", property(lambda self: False))
    vol = aogpu.bake(trimesh.creation.box(), 8, context=ctx, voxelize_method="columns", sweep_method="rows")
    assert {f"gpu_{s}" for s in ("upload", "voxelize", "sweep", "encode", "readback")} <= set(vol.timings)
    assert ctx.timer_query() is ctx.timer_query()


@pytest.mark.parametrize("other_released", [False, True], ids=["other-current", "other-released"])
def test_renderer_objects_stay_in_their_own_context(ctx, other_released):
    """A second context in the process (``aogpu render`` run in-process makes one) must not
    capture the renderer's objects. Before every Renderer method made its context current, a
    renderer made after it lived in the other context under names that, in its own, belonged to
    an earlier renderer: test_golden.py after test_render.py drew a 160x120 corner (or NaN)."""
    mesh = load_mesh(mesh_path("fandisk"))
    volume = bake(mesh, 8, context=ctx)

    def scene(size):
        return standard_scene(mesh, volume, View(), size[0] / size[1])[0]

    with Renderer((96, 72), ctx) as r:
        clean = r.render(scene((96, 72)))
    small = Renderer((40, 30), ctx)                  # a module-scoped renderer, still alive
    small.render(scene((40, 30)))
    other = Context()                                # now the current context
    bake(mesh, 8, context=other)
    if other_released:
        other.release()                              # leaves no context current
    small.release()                                  # the module's teardown
    with Renderer((96, 72), ctx) as r:
        again = r.render(scene((96, 72)))
    other.release()
    assert np.array_equal(again, clean)


def test_default_context_is_replaced_once_released(monkeypatch):
    # On a process-wide default of its own: other tests' objects may live in the real one.
    monkeypatch.setattr(context_module, "_default", None)
    first = context_module.default_context()
    assert context_module.default_context() is first
    first.release()
    second = context_module.default_context()
    try:
        assert second is not first and not second.released
        assert second.renderer
    finally:
        second.release()
