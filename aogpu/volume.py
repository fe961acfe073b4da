"""``AOVolume``: a baked directional-occlusion volume and what it knows about itself.

The files live one layer up, in :mod:`aogpu.export` (npz, KTX2, OpenEXR, raw + JSON), which
imports this module and never the other way round. ``AOVolume.save`` reaches that layer through
the one writer it registers here (:func:`register_writer`), the way a codec plugs into a
container: ``aogpu/__init__`` imports ``aogpu.export``, so the writer is in place whenever
``aogpu`` is.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from . import evaluate
from .grid import Grid
from .mesh import DEFAULT_ALBEDO

#: ``writer(volume, path, encoding) -> Path``: set once by :mod:`aogpu.export` on import.
Writer = Callable[["AOVolume", Path, Optional[str]], Path]
_writer: Optional[Writer] = None


def register_writer(writer: Writer) -> None:
    """Install the file layer's ``write`` (called by :mod:`aogpu.export`; nothing else should)."""
    global _writer
    _writer = writer


@dataclass
class AOVolume:
    """A directional-occlusion volume.

    ``data`` is (nz, ny, nx, 4) float32: per cell the directed solid angle ``(D_hat * W, W)``,
    ``W`` in [0, 1] the fraction of the sphere occluded and ``D_hat`` the unit direction
    toward the occluders (zero where there is none). ``bounds`` is (2, 3) float64 in mesh
    units. ``octants``, when kept, holds the 8 swept values, (8, nz, ny, nx) float32.
    ``distance``, when baked (``distance=True``), is the distance field at the cell centres,
    (nz, ny, nx) float32 in mesh units, negative inside a closed mesh
    (``settings["distance"]`` says whether it is signed).
    """

    data: np.ndarray
    bounds: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)
    octants: Optional[np.ndarray] = None
    timings: dict[str, float] = field(default_factory=dict)
    distance: Optional[np.ndarray] = None

    @property
    def resolution(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``."""
        nz, ny, nx = self.data.shape[:3]
        return (nx, ny, nz)

    @property
    def grid(self) -> Grid:
        return Grid(self.bounds, self.resolution)

    @property
    def albedo(self) -> tuple[float, float, float]:
        """The model's diffuse reflectance (linear RGB) recorded by the bake, for the first
        bounce; volumes from before albedo existed read as :data:`aogpu.mesh.DEFAULT_ALBEDO`."""
        return tuple(float(v) for v in self.settings.get("albedo", DEFAULT_ALBEDO))

    @property
    def W(self) -> np.ndarray:
        """Occluded fraction of the sphere per cell, (nz, ny, nx)."""
        return self.data[..., 3]

    def occlusion(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """AO term (N,) in [0, 1] at ``points`` (N, 3) with ``normals`` (N, 3), mesh coordinates.

        Trilinear sampling and the same cap projection as ``shaders/lib/ao_volume.glsl``.
        Points outside the volume get 0.
        """
        return evaluate.volume_occlusion(self.data, self.bounds, points, normals)

    def world_to_volume(self, model: Optional[np.ndarray] = None) -> np.ndarray:
        """The ``worldToVolume`` matrix (4, 4) of ``aoVolumeOcclusion`` for an object placed by
        ``model`` (4, 4, mesh to world, column vectors; rotation, uniform scale, translation).
        ``None`` means the identity: world and mesh coordinates coincide."""
        uvw = evaluate.uvw_matrix(self.bounds)
        if model is None:
            return uvw
        return uvw @ np.linalg.inv(np.asarray(model, dtype=np.float64))

    # -- files -----------------------------------------------------------------------------
    def save(self, path: os.PathLike | str, encoding: Optional[str] = None) -> Path:
        """Write the volume atomically in the format ``path``'s extension names (``.npz``,
        ``.ktx2``, ``.exr``, ``.raw``; see :data:`aogpu.export.FORMATS`); returns the path.

        Same as :func:`aogpu.export.write`; ``.npz`` holds float32 and no pickle.
        """
        if _writer is None:  # only if aogpu.volume was loaded without the aogpu package
            raise RuntimeError("aogpu.export is not loaded; import aogpu before saving a volume")
        return _writer(self, Path(path), encoding)
