"""The metadata every aogpu volume file carries, and the texel encodings of the export formats.

One JSON object, the same in every format (npz, KTX2, OpenEXR, raw + JSON). It is versioned
by :data:`FORMAT_VERSION`; readers refuse other versions. Keys:

* ``format`` (``"aogpu-volume"``), ``version``, ``aogpu_version`` (the writer's version);
* ``bounds`` ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` in mesh units, ``resolution``
  ``[nx, ny, nz]``, ``axis_order`` ``"zyx"`` and ``texel_order``;
* ``encoding``: how the stored channels map to the directed solid angle ``(xyz, w)``;
* ``method`` and ``settings`` (the bake's), ``timings``;
* ``conventions``: what ``shaders/lib/ao_volume.glsl`` assumes of the texture.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..version import __version__
from ..encode import pack_rgba8, pack_rgba16f, unpack_rgba8
from ..errors import GridError, VolumeFileError
from ..grid import check_bounds
from ..volume import AOVolume

#: The format tag and version every aogpu volume file carries (one definition for every format).
FORMAT_NAME = "aogpu-volume"
FORMAT_VERSION = 1

#: encoding name -> (numpy dtype of a stored channel, scale, bias): value = stored * scale + bias,
#: with RGBA8 read as UNORM (byte / 255). Every encoding stores 4 channels x, y, z, w.
ENCODINGS: dict[str, tuple[np.dtype, list[float], list[float]]] = {
    "rgba8": (np.dtype(np.uint8), [2.0, 2.0, 2.0, 1.0], [-1.0, -1.0, -1.0, 0.0]),
    "rgba16f": (np.dtype(np.float16), [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]),
    "rgba32f": (np.dtype(np.float32), [1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]),
}

#: How far a decoded ``|xyz|`` may exceed ``w`` from rounding alone: RGBA8 moves each decoded
#: xyz component by at most 1/255 (half of its 2/255 step) and w by 0.5/255; float16 rounds
#: by 2^-11 relative.
_RANGE_SLACK = {"rgba8": (float(np.sqrt(3.0)) + 0.5) / 255.0 + 1e-6, "rgba16f": 2e-3, "rgba32f": 1e-5}
#: The largest of these: what a float32 volume that was once decoded from any encoding may show.
RANGE_SLACK = max(_RANGE_SLACK.values())

CONVENTIONS: dict[str, Any] = {
    "shader": "shaders/lib/ao_volume.glsl",
    "entry_point": "aoVolumeOcclusionLocal(sampler3D volume, vec3 uvw, vec3 objectNormal)",
    "uvw": "(p - bounds[0]) / (bounds[1] - bounds[0]), p in mesh (object) coordinates; 0 outside [0,1]^3",
    "texel": "texel (i, j, k) is cell x = i, y = j, z = k; its centre is bounds[0] + (index + 0.5) * cell_size",
    "xyz": "w times the unit direction from the receiver toward the occluders (object space)",
    "w": "fraction of the sphere the occluders cover, in [0, 1]",
    "returned": "occlusion in [0, 1] (0 open sky, 1 fully blocked); shade ambient with 1 - occlusion",
    "octants": "octant o has sign vector s_o: bit 0 of o is x, bit 1 y, bit 2 z; a set bit is +1",
    "texture": {"filter": "LINEAR", "wrap": "CLAMP_TO_EDGE", "srgb": False, "mipmaps": False},
}


def check_encoding(encoding: str) -> str:
    if encoding not in ENCODINGS:
        raise GridError(f"unknown volume encoding {encoding!r}; choose one of {', '.join(ENCODINGS)}")
    return encoding


def encode_data(data: np.ndarray, encoding: str) -> np.ndarray:
    """(nz, ny, nx, 4) float32 to the stored array of ``encoding`` (same shape, its dtype)."""
    check_encoding(encoding)
    if encoding == "rgba8":
        return pack_rgba8(data)
    if encoding == "rgba16f":
        return pack_rgba16f(data)
    return np.ascontiguousarray(data, dtype=np.float32)


def decode_data(stored: np.ndarray, encoding: str) -> np.ndarray:
    """Inverse of :func:`encode_data`, to float32 (exact for the float encodings)."""
    if encoding == "rgba8":
        return unpack_rgba8(stored)
    return np.asarray(stored, dtype=np.float32)


def encoding_description(encoding: str) -> dict[str, Any]:
    dtype, scale, bias = ENCODINGS[check_encoding(encoding)]
    return {
        "name": encoding,
        "channels": ["x", "y", "z", "w"],
        "dtype": dtype.name,
        "byte_order": "little",
        "scale": scale,
        "bias": bias,
        "decode": ("value = (byte / 255) * scale + bias, i.e. xyz = unorm * 2 - 1, w = unorm"
                   if encoding == "rgba8" else "value = stored (no scale or bias)"),
    }


def volume_metadata(volume: AOVolume, encoding: str) -> dict[str, Any]:
    """The metadata object for ``volume`` (an :class:`aogpu.AOVolume`) stored as ``encoding``."""
    settings = dict(volume.settings)
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "aogpu_version": __version__,
        "bounds": np.asarray(volume.bounds, dtype=np.float64).tolist(),
        "resolution": list(volume.resolution),
        "axis_order": "zyx",
        "texel_order": "x fastest, then y, then z (numpy [z, y, x, channel], C order)",
        "encoding": encoding_description(encoding),
        "method": settings.get("method"),
        "settings": settings,
        "timings": dict(volume.timings),
        "conventions": CONVENTIONS,
    }


def metadata_json(meta: dict[str, Any]) -> str:
    try:
        return json.dumps(meta, sort_keys=True, allow_nan=False)
    except ValueError as exc:
        raise VolumeFileError(f"volume metadata is not finite JSON ({exc}); check the settings dict") from None


def parse_metadata(path: Path, text: bytes | str) -> dict[str, Any]:
    """Parse and check the metadata JSON of a file; raises :class:`VolumeFileError`."""
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        meta = json.loads(text)
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise VolumeFileError(f"{path}: aogpu metadata is not valid JSON; the file was damaged or edited") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise VolumeFileError(f"{path} is not an aogpu volume (format tag missing)")
    if type(meta.get("version")) is not int or meta.get("version") != FORMAT_VERSION:  # True == 1
        raise VolumeFileError(
            f"{path} is aogpu volume format version {meta.get('version')!r}; this aogpu reads "
            f"version {FORMAT_VERSION}: re-export it with this version"
        )
    enc = meta.get("encoding")
    if not isinstance(enc, dict) or enc.get("name") not in ENCODINGS:
        raise VolumeFileError(f"{path}: metadata names no known encoding ({', '.join(ENCODINGS)})")
    return meta


def volume_from(path: Path, meta: dict[str, Any], stored: np.ndarray) -> AOVolume:
    """Build the :class:`aogpu.AOVolume` of a file from its metadata and stored texels.

    ``stored`` is (nz, ny, nx, 4) in the encoding's dtype; decoded values are checked to be
    directed solid angles up to the encoding's rounding (nothing is clamped).
    """
    encoding = meta["encoding"]["name"]
    try:
        bounds = check_bounds(meta["bounds"])
        nx, ny, nz = (int(v) for v in meta["resolution"])
    except (GridError, KeyError, TypeError, ValueError) as exc:
        raise VolumeFileError(f"{path}: invalid bounds or resolution in metadata ({exc})") from None
    dtype = ENCODINGS[encoding][0]
    if stored.dtype != dtype or stored.shape != (nz, ny, nx, 4):
        raise VolumeFileError(
            f"{path}: texels are {stored.dtype} {stored.shape}, metadata says {dtype.name} {(nz, ny, nx, 4)}"
        )
    data = np.ascontiguousarray(decode_data(stored, encoding), dtype=np.float32)
    if not np.all(np.isfinite(data)):
        raise VolumeFileError(f"{path}: data contains NaN or Inf")
    w = data[..., 3]
    slack = _RANGE_SLACK[encoding]
    if w.min() < 0.0 or w.max() > 1.0 or np.any(np.linalg.norm(data[..., :3], axis=-1) > w + slack):
        raise VolumeFileError(f"{path}: values outside a directed solid angle's range (w in [0,1], |xyz| <= w)")
    settings, timings = meta.get("settings", {}), meta.get("timings", {})
    if not isinstance(settings, dict) or not isinstance(timings, dict):
        raise VolumeFileError(f"{path}: settings and timings must be JSON objects")
    return AOVolume(data=data, bounds=bounds, settings=settings, timings=timings)
