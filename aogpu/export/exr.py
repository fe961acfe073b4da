"""OpenEXR files for float volumes (the ``openexr`` package).

Layout: one single-part scanline image, RGBA, of width ``nx`` and height ``nz * ny``: the
z slices stacked top to bottom, image row ``z * ny + y`` holding row ``y`` of slice ``z``.
So the pixel buffer is exactly the KTX2/raw texel order (x fastest, then y, then z) and a
loader hands it to a 3D texture upload as it is. A single part (rather than one part per
slice) is what every EXR reader supports, including those without multi-part support, and
the stacked slices read as a flipbook in an image viewer. R, G, B hold xyz and A holds w, as
HALF (``rgba16f``) or FLOAT (``rgba32f``), ZIP-compressed (lossless). The aogpu metadata JSON
is the string attribute ``aogpu.volume`` of the header.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import OutputError, VolumeFileError
from .metadata import ENCODINGS, encode_data, metadata_json, parse_metadata, volume_from, volume_metadata

METADATA_ATTRIBUTE = "aogpu.volume"
EXR_ENCODINGS = ("rgba16f", "rgba32f")


def _openexr():
    try:
        import OpenEXR  # lazy: optional third-party (the export extra)
    except ImportError:
        raise OutputError("OpenEXR support needs the openexr package: pip install 'aogpu[export]'") from None
    return OpenEXR


def write(volume, path: os.PathLike | str, encoding: str = "rgba16f") -> Path:
    """Write ``volume`` as a stacked-slice RGBA EXR in ``encoding`` (rgba16f or rgba32f)."""
    OpenEXR = _openexr()
    path = Path(path)
    if encoding not in EXR_ENCODINGS:
        raise OutputError(f"OpenEXR holds float data: encoding must be {' or '.join(EXR_ENCODINGS)}, not {encoding!r}")
    nz, ny, nx = volume.data.shape[:3]
    pixels = np.ascontiguousarray(encode_data(volume.data, encoding).reshape(nz * ny, nx, 4))
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        METADATA_ATTRIBUTE: metadata_json(volume_metadata(volume, encoding)),
    }
    with atomic_path(path, suffix=".exr") as tmp:
        try:
            OpenEXR.File(header, {"RGBA": pixels}).write(str(tmp))
        except Exception as exc:
            raise OutputError(f"cannot write {path}: {exc}") from None
    return path


def read_channels(path: Path) -> tuple[dict, dict]:
    """The header and the channels (name to pixel array) of an existing EXR file; raises
    :class:`VolumeFileError` (one line) when OpenEXR cannot read it."""
    OpenEXR = _openexr()
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        return f.header(), {name: ch.pixels for name, ch in f.channels().items()}
    except Exception as exc:
        raise VolumeFileError(f"{path} is not a readable OpenEXR file ({' '.join(str(exc).split())})") from None


def read(path: os.PathLike | str):
    """Read an EXR written by :func:`write` back into an :class:`aogpu.AOVolume`."""
    _openexr()
    path = Path(path)
    if not path.is_file():
        raise VolumeFileError(f"volume file not found: {path}")
    header, channels = read_channels(path)
    if METADATA_ATTRIBUTE not in header:
        raise VolumeFileError(f"{path} is an OpenEXR image but not an aogpu volume (no {METADATA_ATTRIBUTE!r})")
    meta = parse_metadata(path, header[METADATA_ATTRIBUTE])
    encoding = meta["encoding"]["name"]
    if encoding not in EXR_ENCODINGS or sorted(channels) != ["A", "B", "G", "R"]:
        raise VolumeFileError(f"{path}: expected channels R, G, B, A in {' or '.join(EXR_ENCODINGS)}")
    try:
        nx, ny, nz = (int(v) for v in meta["resolution"])
    except (KeyError, TypeError, ValueError):
        raise VolumeFileError(f"{path}: invalid resolution in metadata") from None
    dtype = ENCODINGS[encoding][0]
    for name in "RGBA":
        if channels[name].shape != (nz * ny, nx) or channels[name].dtype != dtype:
            raise VolumeFileError(
                f"{path}: channel {name} is {channels[name].dtype} {channels[name].shape}, "
                f"metadata says {dtype.name} {(nz * ny, nx)}"
            )
    stored = np.stack([channels[c] for c in "RGBA"], axis=-1).reshape(nz, ny, nx, 4)
    return volume_from(path, meta, stored)
