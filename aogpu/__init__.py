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
from .options import BakeOptions  # noqa: E402
from .cache import BakeCache  # noqa: E402
from .bake import bake  # noqa: E402
from . import reference  # noqa: E402,F401  (aogpu.reference.bake, the numpy mirror)

__all__ = [
    "AOVolume", "AogpuError", "BakeCache", "BakeOptions", "CellSize", "Context", "ContextError", "GPUError", "Grid",
    "GridError", "Longest", "Mesh", "MeshError", "OCTANT_SIGNS", "OutputError", "SceneError",
    "ShaderError", "VolumeFileError", "bake", "load", "load_mesh",
    "__version__",
]
