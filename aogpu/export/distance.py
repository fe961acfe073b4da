"""The distance field as its own one-channel texture file: KTX2 (R16F/R32F), OpenEXR, raw.

Layouts follow the occlusion formats (``ktx2``, ``exr``, ``raw``) with one channel instead of
four: texels x fastest, then y, then z; EXR stacks the z slices into one channel ``R`` of
width ``nx`` and height ``nz * ny``. Every file carries the volume's metadata plus
``"field": "distance"`` and ``"distance"``, which states the units (mesh units, sampled at
cell centres) and whether the field is signed (negative inside a closed mesh) or unsigned
(an open mesh). The occlusion texture and the distance texture of one bake share bounds and
resolution, so one ``worldToVolume`` serves both (``shaders/lib/ao_distance.glsl``).
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..atomic import atomic_path, atomic_paths
from ..errors import OutputError, VolumeFileError
from . import ktx2
from .exr import _openexr, read_channels
from .metadata import FORMAT_NAME, FORMAT_VERSION, metadata_json, volume_metadata

#: Encodings of the distance texture: numpy type and KTX2 VkFormat.
DISTANCE_ENCODINGS = {"r16f": (np.dtype(np.float16), 76), "r32f": (np.dtype(np.float32), 100)}
METADATA_KEY = "aogpu.distance"
FORMATS = (".ktx2", ".exr", ".raw")


def parse_metadata(path: Path, text: bytes | str) -> dict[str, Any]:
    """The metadata JSON of a distance file: aogpu's format tag and version, a distance encoding."""
    try:
        meta = json.loads(text.decode("utf-8") if isinstance(text, bytes) else text)
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise VolumeFileError(f"{path}: aogpu metadata is not valid JSON; the file was damaged or edited") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME or meta.get("version") != FORMAT_VERSION:
        raise VolumeFileError(f"{path} is not an aogpu volume file of format version {FORMAT_VERSION}")
    enc = meta.get("encoding")
    if not isinstance(enc, dict) or enc.get("name") not in DISTANCE_ENCODINGS:
        raise VolumeFileError(f"{path}: metadata names no distance encoding ({', '.join(DISTANCE_ENCODINGS)})")
    return meta


def distance_metadata(volume, encoding: str) -> dict[str, Any]:
    """The volume's metadata for its distance texture in ``encoding``."""
    if volume.distance is None:
        raise OutputError("this volume has no distance field; bake it with distance=True (--distance-field)")
    if encoding not in DISTANCE_ENCODINGS:
        raise OutputError(f"distance encoding must be one of {', '.join(DISTANCE_ENCODINGS)}, not {encoding!r}")
    meta = volume_metadata(volume, "rgba32f")
    meta["field"] = "distance"
    meta["encoding"] = {"name": encoding, "channels": 1, "scale": [1.0], "bias": [0.0],
                        "decode": "value = stored (mesh units; no scale or bias)"}
    meta["distance"] = dict(volume.settings.get("distance", {}))
    return meta


def _stored(volume, encoding: str) -> np.ndarray:
    dtype = DISTANCE_ENCODINGS[encoding][0]
    field = np.asarray(volume.distance, dtype=np.float32)
    if encoding == "r16f" and np.abs(field).max() > float(np.finfo(np.float16).max):
        raise OutputError("distance values exceed float16's range; use --encoding r32f")
    return np.ascontiguousarray(field.astype(dtype), dtype=dtype.newbyteorder("<"))


def _dfd(encoding: str) -> bytes:
    """The basic data format descriptor of a one-channel signed float texel (R16F or R32F)."""
    bits = 8 * DISTANCE_ENCODINGS[encoding][0].itemsize
    qualifiers = ktx2.KHR_DF_SAMPLE_DATATYPE_FLOAT | ktx2.KHR_DF_SAMPLE_DATATYPE_SIGNED
    word0 = 0 | ((bits - 1) << 16) | ((ktx2.KHR_DF_CHANNEL_RGBSDA_R | qualifiers) << 24)
    sample = struct.pack("<IIII", word0, 0, ktx2._F32_MINUS_ONE, ktx2._F32_ONE)
    block_size = ktx2.BASIC_BLOCK_HEADER + ktx2.SAMPLE_SIZE
    header = struct.pack(
        "<IIIIII",
        ktx2.KHR_DF_VENDORID_KHRONOS | (ktx2.KHR_DF_KHR_DESCRIPTORTYPE_BASICFORMAT << 17),
        ktx2.KHR_DF_VERSIONNUMBER_1_3 | (block_size << 16),
        ktx2.KHR_DF_MODEL_RGBSDA | (ktx2.KHR_DF_PRIMARIES_BT709 << 8) | (ktx2.KHR_DF_TRANSFER_LINEAR << 16),
        0, bits // 8, 0,
    )
    block = header + sample
    return struct.pack("<I", 4 + len(block)) + block


def _ktx2(stored: np.ndarray, encoding: str, meta_json: str) -> bytes:
    nz, ny, nx = stored.shape
    size = DISTANCE_ENCODINGS[encoding][0].itemsize
    dfd = _dfd(encoding)
    kvd = ktx2.build_kvd({ktx2.WRITER_KEY: f"aogpu {__version__}".encode("utf-8") + b"\0",
                          METADATA_KEY: meta_json.encode("utf-8") + b"\0"})
    dfd_offset = ktx2.HEADER_SIZE + ktx2.LEVEL_INDEX_ENTRY
    kvd_offset = dfd_offset + len(dfd)
    level_offset = kvd_offset + len(kvd)
    level_offset += (-level_offset) % 4  # lcm(texel size, 4) = 4 for 2- and 4-byte texels
    level = stored.tobytes()
    head = ktx2.IDENTIFIER + struct.pack(
        "<9I4I2Q3Q", DISTANCE_ENCODINGS[encoding][1], size, nx, ny, nz, 0, 1, 1, 0,
        dfd_offset, len(dfd), kvd_offset, len(kvd), 0, 0, level_offset, len(level), len(level))
    body = head + dfd + kvd
    return body + b"\0" * (level_offset - len(body)) + level


def write_distance(volume, path: os.PathLike | str, encoding: str = "r16f") -> Path:
    """Write ``volume.distance`` to ``path`` (.ktx2, .exr or .raw + .json), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"distance output {path} must end in {', '.join(FORMATS)}")
    meta = distance_metadata(volume, encoding)
    stored = _stored(volume, encoding)
    nz, ny, nx = stored.shape
    if suffix == ".ktx2":
        blob = _ktx2(stored, encoding, metadata_json(meta))
        with atomic_path(path, suffix=".ktx2") as tmp:
            tmp.write_bytes(blob)
    elif suffix == ".exr":
        OpenEXR = _openexr()
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
                  METADATA_KEY: metadata_json(meta)}
        pixels = np.ascontiguousarray(stored.reshape(nz * ny, nx).astype(DISTANCE_ENCODINGS[encoding][0]))
        with atomic_path(path, suffix=".exr") as tmp:
            try:
                OpenEXR.File(header, {"R": pixels}).write(str(tmp))
            except Exception as exc:
                raise OutputError(f"cannot write {path}: {exc}") from None
    else:
        blob = stored.tobytes()
        meta.update(data_file=path.name, byte_length=len(blob), sha256=hashlib.sha256(blob).hexdigest())
        text = json.dumps(meta, indent=1, sort_keys=True, allow_nan=False)
        with atomic_paths((path, ".raw"), (path.with_suffix(".json"), ".json")) as (tmp_raw, tmp_json):
            tmp_raw.write_bytes(blob)
            tmp_json.write_text(text, encoding="utf-8")
    return path


def read_distance(path: os.PathLike | str) -> tuple[np.ndarray, dict[str, Any]]:
    """A distance texture written by :func:`write_distance`: the field (nz, ny, nx) float32
    in mesh units and the metadata; raises :class:`VolumeFileError` otherwise."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise VolumeFileError(f"distance file not found: {path}")
    if suffix == ".ktx2":
        f = ktx2.parse(path.read_bytes(), path)
        if METADATA_KEY not in f.kvd:
            raise VolumeFileError(f"{path} is a KTX2 texture but not an aogpu distance field")
        meta = parse_metadata(path, f.kvd[METADATA_KEY].rstrip(b"\0"))
        encoding = meta["encoding"]["name"]
        if encoding not in DISTANCE_ENCODINGS or f.vk_format != DISTANCE_ENCODINGS[encoding][1] \
                or f.dfd != _dfd(encoding):
            raise VolumeFileError(f"{path}: KTX2 format does not match its distance metadata")
        raw_bytes = f.level0
    elif suffix == ".exr":
        header, channels = read_channels(path)
        if METADATA_KEY not in header or sorted(channels) != ["R"]:
            raise VolumeFileError(f"{path} is not an aogpu distance field (one channel R, {METADATA_KEY!r})")
        meta = parse_metadata(path, header[METADATA_KEY])
        encoding = meta["encoding"]["name"]
        raw_bytes = np.ascontiguousarray(channels["R"], dtype=DISTANCE_ENCODINGS[encoding][0]).tobytes()
    elif suffix in (".raw", ".json"):
        json_path = path.with_suffix(".json")
        meta = parse_metadata(json_path, json_path.read_bytes())
        raw_path = json_path.parent / str(meta.get("data_file", ""))
        if not raw_path.is_file():
            raise VolumeFileError(f"raw distance data not found: {raw_path}")
        raw_bytes = raw_path.read_bytes()
        if len(raw_bytes) != meta.get("byte_length") or hashlib.sha256(raw_bytes).hexdigest() != meta.get("sha256"):
            raise VolumeFileError(f"{raw_path} does not match its sidecar {json_path.name}; re-export")
        encoding = meta["encoding"]["name"]
    else:
        raise VolumeFileError(f"{path}: a distance field is a .ktx2, .exr or .raw (+ .json) file")
    if meta.get("field") != "distance":
        raise VolumeFileError(f"{path} is not an aogpu distance field (metadata 'field' is {meta.get('field')!r})")
    nx, ny, nz = (int(v) for v in meta["resolution"])
    dtype = DISTANCE_ENCODINGS[encoding][0]
    if len(raw_bytes) != nx * ny * nz * dtype.itemsize:
        raise VolumeFileError(f"{path}: {len(raw_bytes)} bytes of texels, metadata says {nx}x{ny}x{nz} {encoding}")
    field = np.frombuffer(raw_bytes, dtype=dtype.newbyteorder("<")).reshape(nz, ny, nx).astype(np.float32)
    if not np.all(np.isfinite(field)):
        raise VolumeFileError(f"{path}: the distance field holds NaN or Inf; re-export it")
    return field, meta
