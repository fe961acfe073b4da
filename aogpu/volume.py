"""``AOVolume``: a baked directional-occlusion volume, its metadata and its ``.npz`` file."""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from . import evaluate
from .atomic import atomic_path
from .errors import VolumeFileError
from .grid import Grid, N_OCTANTS, check_bounds

FORMAT_NAME = "aogpu-volume"
FORMAT_VERSION = 1


@dataclass
class AOVolume:
    """A directional-occlusion volume.

    ``data`` is (nz, ny, nx, 4) float32: per cell the directed solid angle ``(D_hat * W, W)``,
    ``W`` in [0, 1] the fraction of the sphere occluded and ``D_hat`` the unit direction
    toward the occluders (zero where there is none). ``bounds`` is (2, 3) float64 in mesh
    units. ``octants``, when kept, holds the 8 swept values, (8, nz, ny, nx) float32.
    """

    data: np.ndarray
    bounds: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)
    octants: Optional[np.ndarray] = None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def resolution(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``."""
        nz, ny, nx = self.data.shape[:3]
        return (nx, ny, nz)

    @property
    def grid(self) -> Grid:
        return Grid(self.bounds, self.resolution)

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
    def save(self, path: os.PathLike | str) -> Path:
        """Write an ``.npz`` (no pickle) atomically; returns the path."""
        from .export.metadata import volume_metadata

        path = Path(path)
        # The metadata every export format carries (bounds, resolution, encoding, conventions...).
        meta = volume_metadata(self, "rgba32f")
        arrays = {"data": np.ascontiguousarray(self.data, dtype=np.float32),
                  "meta": np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)}
        if self.octants is not None:
            arrays["octants"] = np.ascontiguousarray(self.octants, dtype=np.float32)
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, **arrays)
        return path


def load(path: os.PathLike | str) -> AOVolume:
    """Read a volume written by :meth:`AOVolume.save`; raises :class:`VolumeFileError` otherwise.

    ``.ktx2``, ``.exr``, ``.raw`` and ``.json`` (a raw volume's sidecar) go to :func:`aogpu.export.read`.
    """
    path = Path(path)
    if path.suffix.lower() in (".ktx2", ".exr", ".raw", ".json"):
        from .export import read

        return read(path)
    if not path.is_file():
        raise VolumeFileError(f"volume file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = set(npz.files)
            if "meta" not in names or "data" not in names:
                raise VolumeFileError(f"{path} is not an aogpu volume (no 'meta'/'data' arrays)")
            meta_bytes = npz["meta"]
            data = npz["data"]
            octants = npz["octants"] if "octants" in names else None
    except VolumeFileError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
        raise VolumeFileError(
            f"{path} is not a readable aogpu volume (.npz): {exc}; re-bake or re-save it"
        ) from None
    from .export.metadata import parse_metadata

    meta = parse_metadata(path, bytes(meta_bytes.astype(np.uint8)))
    return _check_loaded(path, meta, data, octants)


def _check_loaded(path: Path, meta: dict, data: np.ndarray, octants: Optional[np.ndarray]) -> AOVolume:
    try:
        bounds = check_bounds(meta["bounds"])
        resolution = [int(v) for v in meta["resolution"]]
    except Exception as exc:
        raise VolumeFileError(f"{path}: invalid bounds or resolution in metadata ({exc})") from None
    nx, ny, nz = resolution
    if data.dtype != np.float32 or data.shape != (nz, ny, nx, 4):
        raise VolumeFileError(
            f"{path}: data is {data.dtype} {data.shape}, expected float32 {(nz, ny, nx, 4)}"
        )
    if not np.all(np.isfinite(data)):
        raise VolumeFileError(f"{path}: data contains NaN or Inf")
    w = data[..., 3]
    # A volume read back from an RGBA8/RGBA16F export and saved again keeps its rounding, so
    # |xyz| may exceed W by that much (RANGE_SLACK); the shader treats it as |xyz| = W.
    from .export.metadata import RANGE_SLACK

    if w.min() < 0.0 or w.max() > 1.0 or np.any(np.linalg.norm(data[..., :3], axis=-1) > w + RANGE_SLACK):
        raise VolumeFileError(f"{path}: values outside a directed solid angle's range (W in [0,1], |xyz| <= W)")
    if octants is not None and (octants.dtype != np.float32 or octants.shape != (N_OCTANTS, nz, ny, nx)):
        raise VolumeFileError(f"{path}: octants are {octants.dtype} {octants.shape}, expected float32 {(8, nz, ny, nx)}")
    settings = meta.get("settings", {})
    timings = meta.get("timings", {})
    if not isinstance(settings, dict) or not isinstance(timings, dict):
        raise VolumeFileError(f"{path}: settings and timings must be JSON objects")
    return AOVolume(data=data, bounds=bounds, settings=settings, octants=octants, timings=timings)
