"""Volume files: the native npz, and KTX2, OpenEXR, raw + JSON for engines. Their one home.

``write(volume, path, encoding=None)`` picks the format from the extension; ``read(path)``
(also ``aogpu.load``) reads any of them back into an :class:`aogpu.AOVolume`, and
``AOVolume.save`` is ``write`` (registered with :mod:`aogpu.volume`, which sits below this
package and does not import it). Every format carries the same
versioned metadata (``aogpu.export.metadata``). Encodings: ``rgba8`` (UNORM, xyz biased as
``xyz * 0.5 + 0.5``), ``rgba16f`` and ``rgba32f``; npz always stores float32.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from .. import volume as _volume
from ..errors import OutputError, VolumeFileError
from ..volume import AOVolume
from . import exr, ktx2, npz, raw
from .metadata import ENCODINGS, volume_metadata

#: extension -> (encodings it accepts, default encoding)
FORMATS: dict[str, tuple[tuple[str, ...], str]] = {
    ".npz": (("rgba32f",), "rgba32f"),
    ".ktx2": (tuple(ktx2.VK_FORMATS), "rgba16f"),
    ".exr": (exr.EXR_ENCODINGS, "rgba16f"),
    ".raw": (tuple(ENCODINGS), "rgba16f"),
}

__all__ = ["ENCODINGS", "FORMATS", "load", "read", "volume_metadata", "write"]


def _suffix(path: Path, what: str, extra: tuple[str, ...] = ()) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS and suffix not in extra:
        names = ", ".join(list(FORMATS) + list(extra))
        raise (OutputError if what == "output" else VolumeFileError)(
            f"{what} {path} has no known volume extension; use one of {names}")
    return suffix


def write(volume: AOVolume, path: os.PathLike | str, encoding: Optional[str] = None) -> Path:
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
    module = {".npz": npz, ".ktx2": ktx2, ".exr": exr, ".raw": raw}[suffix]
    return module.write(volume, path, enc)


def read(path: os.PathLike | str, memory_budget: Optional[object] = None) -> AOVolume:
    """Read a volume file of any aogpu format (``.json`` names a raw volume's sidecar); raises
    :class:`aogpu.VolumeFileError` for anything else.

    An ``.npz`` is held to ``memory_budget`` (:func:`aogpu.memory.resolve_budget`) before any
    array is allocated; the other formats are read as they are.
    """
    path = Path(path)
    suffix = _suffix(path, "volume file", (".json",))
    if suffix == ".npz":
        return npz.read(path, memory_budget)
    if suffix in (".raw", ".json"):
        return raw.read(path)
    return {".ktx2": ktx2, ".exr": exr}[suffix].read(path)


def load(path: os.PathLike | str, memory_budget: Optional[object] = None) -> AOVolume:
    """``aogpu.load``: :func:`read` for the ``.ktx2``, ``.exr``, ``.raw`` and ``.json``
    extensions; any other path is read as the native ``.npz``, whatever its name."""
    path = Path(path)
    if path.suffix.lower() in (".ktx2", ".exr", ".raw", ".json"):
        return read(path)
    return npz.read(path, memory_budget)

_volume.register_writer(write)
