"""Volume files for engines: KTX2, OpenEXR, raw + JSON, and the native npz.

``write(volume, path, encoding=None)`` picks the format from the extension; ``read(path)``
reads any of them back into an :class:`aogpu.AOVolume`. Every format carries the same
versioned metadata (``aogpu.export.metadata``). Encodings: ``rgba8`` (UNORM, xyz biased as
``xyz * 0.5 + 0.5``), ``rgba16f`` and ``rgba32f``; npz always stores float32.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from ..errors import OutputError, VolumeFileError
from . import exr, ktx2, raw
from .metadata import ENCODINGS, volume_metadata

#: extension -> (encodings it accepts, default encoding)
FORMATS: dict[str, tuple[tuple[str, ...], str]] = {
    ".npz": (("rgba32f",), "rgba32f"),
    ".ktx2": (tuple(ktx2.VK_FORMATS), "rgba16f"),
    ".exr": (exr.EXR_ENCODINGS, "rgba16f"),
    ".raw": (tuple(ENCODINGS), "rgba16f"),
}

__all__ = ["ENCODINGS", "FORMATS", "read", "volume_metadata", "write"]


def _suffix(path: Path, what: str, extra: tuple[str, ...] = ()) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS and suffix not in extra:
        names = ", ".join(list(FORMATS) + list(extra))
        raise (OutputError if what == "output" else VolumeFileError)(
            f"{what} {path} has no known volume extension; use one of {names}")
    return suffix


def write(volume, path: os.PathLike | str, encoding: Optional[str] = None) -> Path:
    """Write ``volume`` to ``path`` in the format its extension names; returns the path.

    ``encoding`` defaults per format (``FORMATS``); one a format cannot hold raises
    :class:`aogpu.OutputError`.
    """
    path = Path(path)
    suffix = _suffix(path, "output")
    allowed, default = FORMATS[suffix]
    enc = default if encoding is None else encoding
    if enc not in allowed:
        raise OutputError(f"{suffix} files hold {' or '.join(allowed)}, not {enc!r}")
    if suffix == ".npz":
        return volume.save(path)
    module = {".ktx2": ktx2, ".exr": exr, ".raw": raw}[suffix]
    return module.write(volume, path, enc)


def read(path: os.PathLike | str):
    """Read a volume file of any aogpu format (``.json`` names a raw volume's sidecar)."""
    from ..volume import load

    path = Path(path)
    suffix = _suffix(path, "volume file", (".json",))
    if suffix == ".npz":
        return load(path)
    if suffix in (".raw", ".json"):
        return raw.read(path)
    return {".ktx2": ktx2, ".exr": exr}[suffix].read(path)
