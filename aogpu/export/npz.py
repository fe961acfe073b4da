"""The native ``.npz`` volume file: float32 ``data``, optional ``octants``, ``meta`` JSON.

Read without unpickling: the metadata first, then each ``.npy`` header is held to the shape
the metadata names before its array is read.
"""

from __future__ import annotations

import json
import os
import struct
import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Optional

import numpy as np

from ..atomic import atomic_path
from ..errors import GridError, OutputError, VolumeFileError
from ..grid import N_OCTANTS, check_bounds, parse_resolution
from ..memory import format_bytes, resolve_budget
from ..volume import AOVolume
from .metadata import RANGE_SLACK, parse_metadata, volume_metadata

#: Archive members a volume file may hold (``np.savez`` names them ``<array>.npy``).
_MEMBERS = ("meta.npy", "data.npy", "octants.npy", "distance.npy")
#: The metadata is a few hundred bytes of JSON; anything far larger is not ours.
_MAX_META_BYTES = 1 << 20
#: What a damaged archive, member or ``.npy`` header can raise while it is parsed. Pickles
#: are never read: only plain dtypes are accepted and the arrays are built with frombuffer.
_PARSE_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, KeyError,
                 NotImplementedError, RuntimeError, struct.error, SyntaxError, TypeError,
                 OverflowError, IndexError, UnicodeDecodeError, tokenize.TokenError)


def write(volume: AOVolume, path: Path, encoding: str = "rgba32f") -> Path:
    """Write ``volume`` as an ``.npz`` (float32, no pickle) atomically; returns the path."""
    if encoding != "rgba32f":
        raise OutputError(f".npz files hold rgba32f, not {encoding!r}")
    # The metadata every export format carries (bounds, resolution, encoding, conventions...).
    meta = volume_metadata(volume, "rgba32f")
    arrays = {"data": np.ascontiguousarray(volume.data, dtype=np.float32),
              "meta": np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)}
    if volume.octants is not None:
        arrays["octants"] = np.ascontiguousarray(volume.octants, dtype=np.float32)
    if volume.distance is not None:
        arrays["distance"] = np.ascontiguousarray(volume.distance, dtype=np.float32)
    # Stored, not deflated: float32 volumes deflate to ~85% of their size (bunny 32³: 512 KiB
    # to 434 KiB) for 13-15 ms of zlib, a tenth of a whole `aogpu bake` process.
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    return path


def read(path: os.PathLike | str, memory_budget: Optional[object] = None) -> AOVolume:
    """Read a volume ``.npz`` written by :func:`write`; raises :class:`VolumeFileError` otherwise.

    The metadata is read and checked first, so the array headers are held to the shapes it
    names before any array is read, and no array larger than ``memory_budget`` (see
    :func:`aogpu.memory.resolve_budget`) is ever allocated.
    """
    path = Path(path)
    if not path.exists():
        raise VolumeFileError(f"volume file not found: {path}")
    if not path.is_file():
        raise VolumeFileError(f"volume path is not a file: {path}")
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            if "meta.npy" not in names or "data.npy" not in names:
                raise VolumeFileError(f"{path} is not an aogpu volume (no 'meta'/'data' arrays)")
            extra = sorted(set(names) - set(_MEMBERS))
            if extra:
                raise VolumeFileError(f"{path} is not an aogpu volume (unexpected member {extra[0]!r})")
            meta = _parse_meta(path, _read_npy(path, zf, "meta.npy", np.uint8, None, _MAX_META_BYTES))
            nx, ny, nz = meta["resolution"]
            budget = resolve_budget(memory_budget)
            want = 16 * nx * ny * nz * (3 if "octants.npy" in names else 1) \
                + (4 * nx * ny * nz if "distance.npy" in names else 0)
            if want > budget:
                raise VolumeFileError(
                    f"{path}: a {nx}x{ny}x{nz} volume needs {format_bytes(want)}, above the memory "
                    f"budget of {format_bytes(budget)}; raise it (memory_budget= or AOGPU_MEMORY_BUDGET)"
                )
            data = _read_npy(path, zf, "data.npy", np.float32, (nz, ny, nx, 4))
            octants = (_read_npy(path, zf, "octants.npy", np.float32, (N_OCTANTS, nz, ny, nx))
                       if "octants.npy" in names else None)
            distance = (_read_npy(path, zf, "distance.npy", np.float32, (nz, ny, nx))
                        if "distance.npy" in names else None)
    except VolumeFileError:
        raise
    except _PARSE_ERRORS as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise VolumeFileError(
            f"{path} is not a readable aogpu volume (.npz): {first}; re-bake or re-save it"
        ) from None
    volume = _check_loaded(path, meta, data, octants)
    if distance is not None:
        if not np.all(np.isfinite(distance)):
            raise VolumeFileError(f"{path}: the distance field holds NaN or Inf; the file was damaged, re-bake it")
        if not isinstance(volume.settings.get("distance"), dict):
            raise VolumeFileError(f"{path}: a distance field without its metadata (units, sign); re-bake it")
        volume.distance = distance
    return volume


def _read_npy(path: Path, zf: zipfile.ZipFile, member: str, dtype: type,
              shape: Optional[tuple[int, ...]], max_bytes: Optional[int] = None) -> np.ndarray:
    """One ``.npy`` member with exactly ``dtype`` (little-endian) and ``shape`` (1-D if None)."""
    with zf.open(member) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            header = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            header = np.lib.format.read_array_header_2_0(f)
        else:
            raise VolumeFileError(f"{path}: {member} has .npy version {version}, expected 1.0 or 2.0")
        got_shape, fortran, got_dtype = header
        expected = np.dtype(dtype).newbyteorder("<")
        if got_dtype != expected:
            raise VolumeFileError(f"{path}: {member} holds {got_dtype}, expected {expected}")
        if shape is None:
            if len(got_shape) != 1:
                raise VolumeFileError(f"{path}: {member} has shape {got_shape}, expected 1-D")
        elif tuple(got_shape) != shape:
            raise VolumeFileError(f"{path}: {member} has shape {tuple(got_shape)}, expected {shape}")
        count = int(np.prod(got_shape, dtype=np.int64))
        n_bytes = count * expected.itemsize
        if max_bytes is not None and n_bytes > max_bytes:
            raise VolumeFileError(f"{path}: {member} is {n_bytes} bytes, far larger than an aogpu volume's")
        raw = f.read(n_bytes)
        if len(raw) != n_bytes:
            raise VolumeFileError(f"{path}: {member} is truncated ({len(raw)} of {n_bytes} bytes)")
        if f.read(1):  # also reaches the end of the member, where zipfile checks its CRC
            raise VolumeFileError(f"{path}: {member} has trailing bytes after its array")
    arr = np.frombuffer(raw, dtype=expected).astype(dtype)
    return arr.reshape(got_shape[::-1]).T if fortran else arr.reshape(got_shape)


def _parse_meta(path: Path, meta_bytes: np.ndarray) -> dict:
    meta = parse_metadata(path, meta_bytes.tobytes())
    try:
        meta["bounds"] = check_bounds(meta["bounds"])
        res = meta["resolution"]
        if not isinstance(res, list) or any(type(v) is not int for v in res):
            raise GridError(f"resolution must be a list of 3 integers, got {res!r}")
        meta["resolution"] = parse_resolution(res)
    except (GridError, KeyError) as exc:
        raise VolumeFileError(f"{path}: invalid bounds or resolution in metadata ({exc})") from None
    return meta


def _check_loaded(path: Path, meta: dict, data: np.ndarray, octants: Optional[np.ndarray]) -> AOVolume:
    bounds = meta["bounds"]
    nx, ny, nz = meta["resolution"]
    if not np.all(np.isfinite(data)):
        raise VolumeFileError(f"{path}: data contains NaN or Inf; the file was damaged or edited, re-bake it")
    w = data[..., 3]
    # A volume read back from an RGBA8/RGBA16F export and saved again keeps its rounding, so
    # |xyz| may exceed W by that much (RANGE_SLACK); the shader treats it as |xyz| = W.
    with np.errstate(over="ignore"):  # a huge edited value overflows to inf, which fails below
        length = np.linalg.norm(data[..., :3], axis=-1)
    if w.min() < 0.0 or w.max() > 1.0 or np.any(length > w + RANGE_SLACK):
        raise VolumeFileError(
            f"{path}: values outside a directed solid angle's range (W in [0,1], |xyz| <= W); "
            "the file was damaged or edited, re-bake it"
        )
    if octants is not None and not (np.all(np.isfinite(octants)) and octants.min() >= 0.0
                                    and octants.max() <= 1.0):
        raise VolumeFileError(f"{path}: octant values outside [0, 1]; the file was damaged or edited, re-bake it")
    settings = meta.get("settings", {})
    timings = meta.get("timings", {})
    if not isinstance(settings, dict) or not isinstance(timings, dict):
        raise VolumeFileError(f"{path}: settings and timings must be JSON objects")
    return AOVolume(data=data, bounds=bounds, settings=settings, octants=octants, timings=timings)
