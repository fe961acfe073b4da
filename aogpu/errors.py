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
