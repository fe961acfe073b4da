"""Shared fixtures. GPU tests use one session-wide context (llvmpipe in CI)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
#: The shared test meshes: beside the checkout (``../shared/meshes``, as the CLI's default), or
#: wherever ``AOGPU_MESHES`` says (a worktree or a clone somewhere else).
SHARED_MESHES = Path(os.environ.get("AOGPU_MESHES") or REPO.parent / "shared" / "meshes")
#: Logs a test's helper processes write (Xvfb, the viewer, Chromium's console); ``.ci/run``
#: prints their last lines when a run fails.
LOGS = REPO / "tests" / "output" / "logs"
MESH_NAMES = ["plant2", "stanford-bunny", "spot", "teapot", "fandisk"]


@pytest.fixture(scope="session")
def ctx():
    from aogpu import Context

    context = Context()
    yield context
    context.release()


@pytest.fixture(autouse=True)
def _no_gl_state_left_behind(request):
    """Tests that use the shared context ``ctx`` start with it current and must leave it sound.

    Before: a test that released its own context leaves none current, and GL calls a later test
    makes straight through ``ctx.gl`` (``ctx.gl.buffer(...)``) then go nowhere: the buffer is
    not one of ``ctx``'s, and binding it failed with GL_INVALID_OPERATION, in whichever test came
    next (a soak found it in random order). After: the test fails itself if it left a GL error
    pending or a released framebuffer bound. moderngl remembers the bound framebuffer and binds
    it again after making the next one; when that one was released, the next raster bake on
    the context failed with GL_INVALID_OPERATION (another soak finding)."""
    if "ctx" in request.fixturenames:
        request.getfixturevalue("ctx").make_current()
    yield
    if "ctx" not in request.fixturenames:
        return
    context = request.getfixturevalue("ctx")
    if context.released:
        return
    context.make_current()
    pending = context.gl.error
    context.gl.empty_framebuffer((1, 1)).release()  # binds the remembered framebuffer again
    rebind = context.gl.error
    context.unbind_framebuffer()
    assert pending == "GL_NO_ERROR", f"the test left {pending} pending on the shared GL context"
    assert rebind == "GL_NO_ERROR", ("the test released a framebuffer while it was bound "
                                     "(call Context.unbind_framebuffer() first)")


@pytest.fixture(scope="session")
def shared_meshes() -> Path:
    # A missing folder is a broken checkout, not a reason to skip: fail loudly.
    assert SHARED_MESHES.is_dir(), f"expected the shared test meshes at {SHARED_MESHES}"
    return SHARED_MESHES


def mesh_path(name: str) -> Path:
    path = SHARED_MESHES / f"{name}.obj"
    assert path.is_file(), f"missing shared mesh {path}"
    return path


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
