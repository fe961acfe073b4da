"""Raw texels plus a JSON sidecar, for engines with their own loader.

``NAME.raw`` holds the texels with no header: 4 channels (x, y, z, w) per texel, x fastest,
then y, then z, little-endian, in the encoding's type (uint8 UNORM, float16 or float32).
``NAME.json`` holds the aogpu metadata plus ``data_file`` (the raw file's name, relative to the
JSON), ``byte_length`` and ``sha256``, so a raw file that does not belong to its sidecar is
refused. Either file's path may be given to :func:`read`.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_paths
from ..errors import OutputError, VolumeFileError
from .metadata import ENCODINGS, encode_data, parse_metadata, volume_from, volume_metadata


def sidecar_path(path: os.PathLike | str) -> Path:
    """``NAME.json`` beside ``NAME.raw``."""
    return Path(path).with_suffix(".json")


def write(volume, path: os.PathLike | str, encoding: str = "rgba16f") -> Path:
    """Write ``NAME.raw`` and its ``NAME.json``; returns the raw file's path."""
    path = Path(path)
    if path.suffix.lower() != ".raw":
        raise OutputError(f"raw output {path} must end in .raw (the sidecar goes beside it as .json)")
    if encoding not in ENCODINGS:
        raise OutputError(f"raw encoding must be one of {', '.join(ENCODINGS)}, not {encoding!r}")
    stored = encode_data(volume.data, encoding)
    blob = np.ascontiguousarray(stored, dtype=stored.dtype.newbyteorder("<")).tobytes()
    meta = volume_metadata(volume, encoding)
    meta["data_file"] = path.name
    meta["byte_length"] = len(blob)
    meta["sha256"] = hashlib.sha256(blob).hexdigest()
    text = json.dumps(meta, indent=1, sort_keys=True, allow_nan=False)
    # Both temporaries are complete before either is renamed, the two renames are one step a
    # signal cannot split, and the sidecar lands last: a reader never finds a sidecar whose
    # raw file is missing or stale.
    with atomic_paths((path, ".raw"), (sidecar_path(path), ".json")) as (tmp_raw, tmp_json):
        tmp_raw.write_bytes(blob)
        tmp_json.write_text(text, encoding="utf-8")
    return path


def read(path: os.PathLike | str):
    """Read ``NAME.raw`` + ``NAME.json`` (either path) back into an :class:`aogpu.AOVolume`."""
    path = Path(path)
    json_path = path if path.suffix.lower() == ".json" else sidecar_path(path)
    if not json_path.is_file():
        raise VolumeFileError(f"volume sidecar not found: {json_path} (a .raw volume needs its .json beside it)")
    try:
        text = json_path.read_bytes()
    except OSError as exc:
        raise VolumeFileError(f"cannot read {json_path}: {exc.strerror or exc}") from None
    meta = parse_metadata(json_path, text)
    name = meta.get("data_file")
    if not isinstance(name, str) or Path(name).name != name:
        raise VolumeFileError(f"{json_path}: 'data_file' must name a file beside the sidecar")
    raw_path = json_path.parent / name
    try:
        blob = raw_path.read_bytes()
    except FileNotFoundError:
        raise VolumeFileError(f"raw volume data not found: {raw_path} (named by {json_path})") from None
    if len(blob) != meta.get("byte_length") or hashlib.sha256(blob).hexdigest() != meta.get("sha256"):
        raise VolumeFileError(
            f"{raw_path} ({len(blob)} bytes) does not match its sidecar {json_path.name} "
            f"(byte_length {meta.get('byte_length')}, sha256); the pair is truncated or mixed up: re-export"
        )
    dtype = ENCODINGS[meta["encoding"]["name"]][0]
    try:
        nx, ny, nz = (int(v) for v in meta["resolution"])
        stored = np.frombuffer(blob, dtype=dtype.newbyteorder("<")).reshape(nz, ny, nx, 4).astype(dtype)
    except (KeyError, TypeError, ValueError) as exc:
        raise VolumeFileError(f"{json_path}: resolution does not fit the raw data ({exc})") from None
    return volume_from(json_path, meta, stored)
