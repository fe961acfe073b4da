"""aogpu: directional ambient-occlusion volumes baked on the GPU (Willmott 2013).

Flow: mesh -> bounds/grid -> voxelise -> sweep -> encode -> AOVolume -> evaluate or render.
"""

from .version import __version__
from .errors import (AogpuError, ContextError, GPUError, GridError, MeshError,
                     OutputError, SceneError, ShaderError, VolumeFileError)
from .gl.context import Context
from .mesh import Mesh, load_mesh
from .grid import CellSize, Grid, Longest, OCTANT_SIGNS
from .volume import AOVolume
from .export import load  # the file formats; importing them gives AOVolume.save its writer
from .options import BakeOptions
from .cache import BakeCache
from .bake import bake
from .mesh import prepare


#: Loaded on first use, because a single bake never needs them: the numpy mirror of every
#: stage, and the batch bake (concurrent.futures imports logging, ~20 ms).
_LAZY = {"reference": (".reference", None), "batch": (".batch", None), "bake_many": (".batch", "bake_many")}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module_name, attribute = _LAZY[name]
        module = importlib.import_module(module_name, __name__)
        return module if attribute is None else getattr(module, attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AOVolume", "AogpuError", "BakeCache", "BakeOptions", "CellSize", "Context", "ContextError", "GPUError", "Grid",
    "GridError", "Longest", "Mesh", "MeshError", "OCTANT_SIGNS", "OutputError", "SceneError",
    "ShaderError", "VolumeFileError", "bake", "bake_many", "load", "load_mesh", "prepare",
    "__version__",
]
