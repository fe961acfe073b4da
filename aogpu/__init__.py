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
from . import reference  # noqa: F401  (aogpu.reference.bake, the numpy mirror)

__all__ = [
    "AOVolume", "AogpuError", "BakeCache", "BakeOptions", "CellSize", "Context", "ContextError", "GPUError", "Grid",
    "GridError", "Longest", "Mesh", "MeshError", "OCTANT_SIGNS", "OutputError", "SceneError",
    "ShaderError", "VolumeFileError", "bake", "load", "load_mesh",
    "__version__",
]
