"""aogpu: directional ambient-occlusion volumes baked on the GPU (Willmott 2013).

Flow: mesh -> bounds/grid -> voxelise -> sweep -> encode -> AOVolume -> evaluate or render.
"""

__version__ = "0.1.0"

from .errors import (AogpuError, ContextError, GPUError, GridError, MeshError,  # noqa: E402
                     OutputError, SceneError, ShaderError, VolumeFileError)
from .gl.context import Context  # noqa: E402
from .mesh import Mesh, load_mesh  # noqa: E402
from .grid import CellSize, Grid, Longest, OCTANT_SIGNS  # noqa: E402
from .volume import AOVolume, load  # noqa: E402
from .cache import BakeCache  # noqa: E402
from .bake import bake  # noqa: E402
from .mesh import prepare  # noqa: E402


def __getattr__(name: str):
    # ``aogpu.reference`` (the numpy mirror of every stage) on first use: a bake never needs it.
    if name == "reference":
        import importlib

        return importlib.import_module(".reference", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AOVolume", "AogpuError", "BakeCache", "CellSize", "Context", "ContextError", "GPUError", "Grid",
    "GridError", "Longest", "Mesh", "MeshError", "OCTANT_SIGNS", "OutputError", "SceneError",
    "ShaderError", "VolumeFileError", "bake", "load", "load_mesh", "prepare",
    "__version__",
]
