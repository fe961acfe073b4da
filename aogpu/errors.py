"""Typed exceptions. Every message says what is wrong and what to do about it."""

from __future__ import annotations


class AogpuError(Exception):
    """Base class of every error aogpu raises on purpose."""


class ContextError(AogpuError):
    """No usable OpenGL 4.3+ context could be created."""


class MeshError(AogpuError):
    """The mesh input is missing, unreadable or invalid."""


class GridError(AogpuError):
    """The bounds, resolution or growth parameter of a bake are invalid."""


class ShaderError(AogpuError):
    """A GLSL source could not be found, included or compiled."""


class VolumeFileError(AogpuError):
    """A saved volume file is missing, truncated, foreign or of another version."""


class OutputError(AogpuError):
    """An output file could not be written."""


class SceneError(AogpuError):
    """A render scene, camera or model transform is invalid."""


class GPUError(AogpuError):
    """The GL driver reported an error while a stage ran (its output can't be trusted)."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the work (the CLI exits with 128 + ``signum``).

    A ``KeyboardInterrupt``, not an :class:`AogpuError`: ``except Exception`` and ``except
    AogpuError`` let it through, so every ``finally`` and context manager on the way runs.
    ``not_done`` names the inputs a batch did not finish (the CLI's message lists them).
    """

    def __init__(self, signum: int, not_done: tuple[str, ...] = ()) -> None:
        super().__init__(signum)
        self.signum = int(signum)
        self.not_done = tuple(not_done)
