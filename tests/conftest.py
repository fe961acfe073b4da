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
