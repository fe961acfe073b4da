"""KTX 2.0 files: one-level 3D textures, written and read from the Khronos KTX 2.0 specification.

Layout of what :func:`build` writes (all integers little-endian; offsets from the file start):

====================  ======  =================================================================
identifier            0       12 bytes ``«KTX 20»\\r\\n\\x1a\\n``
header                12      vkFormat, typeSize, pixelWidth/Height/Depth, layerCount (0),
                              faceCount (1), levelCount (1), supercompressionScheme (0): 9 x u32
index                 48      dfdByteOffset, dfdByteLength, kvdByteOffset, kvdByteLength (u32),
                              sgdByteOffset, sgdByteLength (u64; 0, no supercompression data)
level index           80      byteOffset, byteLength, uncompressedByteLength (u64) of level 0
DFD                   104     dfdTotalSize (u32) + one basic data format descriptor block
                              (Khronos Data Format 1.3): 24 bytes + 16 per sample, 4 samples
key/value data        196     entries sorted by key bytes: u32 length, key NUL value, padded to 4
level 0               align   texels x fastest, then y, then z; offset aligned to lcm(texel size, 4)
====================  ======  =================================================================

Keys: ``KTXwriter`` (the spec's recommended writer id) and ``aogpu.volume`` (the aogpu metadata
JSON, NUL-terminated). aogpu reads back only what it writes: RGBA8 UNORM, RGBA16F, RGBA32F.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from math import lcm
from pathlib import Path

import numpy as np

from ..version import __version__
from ..atomic import atomic_path
from ..errors import OutputError, VolumeFileError
from .metadata import ENCODINGS, encode_data, metadata_json, parse_metadata, volume_from, volume_metadata

IDENTIFIER = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
HEADER_SIZE = 80          # identifier + 9 u32 + 4 u32 + 2 u64
LEVEL_INDEX_ENTRY = 24    # 3 u64 per level
METADATA_KEY = "aogpu.volume"
WRITER_KEY = "KTXwriter"

#: Vulkan format numbers (VkFormat) of the encodings.
VK_FORMAT_R8G8B8A8_UNORM = 37
VK_FORMAT_R16G16B16A16_SFLOAT = 97
VK_FORMAT_R32G32B32A32_SFLOAT = 109
VK_FORMATS = {"rgba8": VK_FORMAT_R8G8B8A8_UNORM, "rgba16f": VK_FORMAT_R16G16B16A16_SFLOAT,
              "rgba32f": VK_FORMAT_R32G32B32A32_SFLOAT}
ENCODING_OF_VK = {v: k for k, v in VK_FORMATS.items()}

# Khronos Data Format Specification 1.3 constants (basic descriptor block).
KHR_DF_VENDORID_KHRONOS = 0
KHR_DF_KHR_DESCRIPTORTYPE_BASICFORMAT = 0
KHR_DF_VERSIONNUMBER_1_3 = 2
KHR_DF_MODEL_RGBSDA = 1
KHR_DF_PRIMARIES_BT709 = 1
KHR_DF_TRANSFER_LINEAR = 1
KHR_DF_FLAG_ALPHA_STRAIGHT = 0
KHR_DF_CHANNEL_RGBSDA_R, KHR_DF_CHANNEL_RGBSDA_G, KHR_DF_CHANNEL_RGBSDA_B = 0, 1, 2
KHR_DF_CHANNEL_RGBSDA_A = 15
KHR_DF_SAMPLE_DATATYPE_SIGNED = 0x40
KHR_DF_SAMPLE_DATATYPE_FLOAT = 0x80
BASIC_BLOCK_HEADER = 24
SAMPLE_SIZE = 16
_F32_MINUS_ONE = struct.unpack("<I", struct.pack("<f", -1.0))[0]  # 0xBF800000
_F32_ONE = struct.unpack("<I", struct.pack("<f", 1.0))[0]          # 0x3F800000


def _pad(n: int, align: int) -> int:
    return (-n) % align


def texel_size(encoding: str) -> int:
    """Bytes per texel: 4 channels of the encoding's type."""
    return 4 * ENCODINGS[encoding][0].itemsize


def build_dfd(encoding: str) -> bytes:
    """dfdTotalSize followed by the basic descriptor block of the encoding's VkFormat."""
    type_bytes = ENCODINGS[encoding][0].itemsize
    bits = 8 * type_bytes
    samples = []
    for i, channel in enumerate((KHR_DF_CHANNEL_RGBSDA_R, KHR_DF_CHANNEL_RGBSDA_G,
                                 KHR_DF_CHANNEL_RGBSDA_B, KHR_DF_CHANNEL_RGBSDA_A)):
        if encoding == "rgba8":
            qualifiers, lower, upper = 0, 0, 255                    # UNORM: 0..255 maps to 0..1
        else:
            qualifiers = KHR_DF_SAMPLE_DATATYPE_FLOAT | KHR_DF_SAMPLE_DATATYPE_SIGNED
            lower, upper = _F32_MINUS_ONE, _F32_ONE                 # SFLOAT: -1.0 .. 1.0
        word0 = (i * bits) | ((bits - 1) << 16) | ((channel | qualifiers) << 24)
        samples.append(struct.pack("<IIII", word0, 0, lower, upper))
    block_size = BASIC_BLOCK_HEADER + SAMPLE_SIZE * len(samples)
    header = struct.pack(
        "<IIIIII",
        KHR_DF_VENDORID_KHRONOS | (KHR_DF_KHR_DESCRIPTORTYPE_BASICFORMAT << 17),
        KHR_DF_VERSIONNUMBER_1_3 | (block_size << 16),
        KHR_DF_MODEL_RGBSDA | (KHR_DF_PRIMARIES_BT709 << 8) | (KHR_DF_TRANSFER_LINEAR << 16)
        | (KHR_DF_FLAG_ALPHA_STRAIGHT << 24),
        0,                      # texelBlockDimension0..3 = 1x1x1x1, stored as size - 1
        texel_size(encoding),   # bytesPlane0; bytesPlane1..3 = 0
        0,                      # bytesPlane4..7 = 0
    )
    block = header + b"".join(samples)
    return struct.pack("<I", 4 + len(block)) + block


def build_kvd(entries: dict[str, bytes]) -> bytes:
    """Key/value data: entries sorted by the keys' UTF-8 bytes, each padded to 4 bytes."""
    out = bytearray()
    for key in sorted(entries, key=lambda k: k.encode("utf-8")):
        kv = key.encode("utf-8") + b"\0" + entries[key]
        out += struct.pack("<I", len(kv)) + kv + b"\0" * _pad(len(kv), 4)
    return bytes(out)


def build(stored: np.ndarray, encoding: str, meta_json: str) -> bytes:
    """The bytes of a KTX2 file holding ``stored`` (nz, ny, nx, 4) in ``encoding``."""
    nz, ny, nx = stored.shape[:3]
    type_bytes = ENCODINGS[encoding][0].itemsize
    dfd = build_dfd(encoding)
    kvd = build_kvd({WRITER_KEY: f"aogpu {__version__}".encode("utf-8") + b"\0",
                     METADATA_KEY: meta_json.encode("utf-8") + b"\0"})
    dfd_offset = HEADER_SIZE + LEVEL_INDEX_ENTRY            # already 4-aligned
    kvd_offset = dfd_offset + len(dfd)                      # dfd is a multiple of 4 bytes
    level_offset = kvd_offset + len(kvd)
    level_offset += _pad(level_offset, lcm(texel_size(encoding), 4))
    level = np.ascontiguousarray(stored, dtype=ENCODINGS[encoding][0].newbyteorder("<")).tobytes()
    head = IDENTIFIER + struct.pack(
        "<9I4I2Q3Q",
        VK_FORMATS[encoding], type_bytes, nx, ny, nz,
        0,  # layerCount: not an array texture
        1,  # faceCount
        1,  # levelCount: one level, no mipmaps
        0,  # supercompressionScheme: none
        dfd_offset, len(dfd), kvd_offset, len(kvd),
        0, 0,  # no supercompression global data
        level_offset, len(level), len(level),
    )
    body = head + dfd + kvd
    return body + b"\0" * (level_offset - len(body)) + level


@dataclass
class KTX2File:
    """The parsed fields of a KTX2 file (what :func:`parse` checks and the tests inspect)."""

    vk_format: int
    type_size: int
    width: int
    height: int
    depth: int
    layer_count: int
    face_count: int
    level_count: int
    supercompression: int
    dfd_offset: int
    dfd_length: int
    kvd_offset: int
    kvd_length: int
    sgd_offset: int
    sgd_length: int
    levels: list[tuple[int, int, int]]
    dfd: bytes
    kvd: dict[str, bytes]
    kvd_order: list[str]
    level0: bytes


def parse(blob: bytes, path: Path | str = "<bytes>") -> KTX2File:
    """Parse and check the structure of a KTX2 file; raises :class:`VolumeFileError`."""
    if len(blob) < len(IDENTIFIER) or blob[: len(IDENTIFIER)] != IDENTIFIER:
        raise VolumeFileError(f"{path} is not a KTX2 file (identifier bytes missing)")
    if len(blob) < HEADER_SIZE:
        raise VolumeFileError(f"{path}: KTX2 file truncated inside its header ({len(blob)} bytes)")
    fields = struct.unpack_from("<9I4I2Q", blob, len(IDENTIFIER))
    level_count = fields[7]
    n_levels = max(level_count, 1)
    if len(blob) < HEADER_SIZE + LEVEL_INDEX_ENTRY * n_levels:
        raise VolumeFileError(f"{path}: KTX2 file truncated inside its level index")
    levels = [struct.unpack_from("<3Q", blob, HEADER_SIZE + LEVEL_INDEX_ENTRY * i) for i in range(n_levels)]
    f = KTX2File(*fields, levels=levels, dfd=b"", kvd={}, kvd_order=[], level0=b"")
    for name, offset, length in (("data format descriptor", f.dfd_offset, f.dfd_length),
                                 ("key/value data", f.kvd_offset, f.kvd_length),
                                 ("level 0", levels[0][0], levels[0][1])):
        if offset + length > len(blob):
            raise VolumeFileError(
                f"{path}: KTX2 {name} runs past the end of the file ({offset}+{length} > {len(blob)} bytes); "
                "the file is truncated"
            )
    f.dfd = blob[f.dfd_offset: f.dfd_offset + f.dfd_length]
    kvd = blob[f.kvd_offset: f.kvd_offset + f.kvd_length]
    pos = 0
    while pos < len(kvd):
        if pos + 4 > len(kvd):
            raise VolumeFileError(f"{path}: KTX2 key/value data is malformed")
        (n,) = struct.unpack_from("<I", kvd, pos)
        entry = kvd[pos + 4: pos + 4 + n]
        if len(entry) != n or b"\0" not in entry:
            raise VolumeFileError(f"{path}: KTX2 key/value entry at byte {f.kvd_offset + pos} is malformed")
        key, value = entry.split(b"\0", 1)
        try:
            name = key.decode("utf-8")
        except UnicodeDecodeError:
            raise VolumeFileError(f"{path}: KTX2 key at byte {f.kvd_offset + pos} is not UTF-8") from None
        f.kvd[name] = value
        f.kvd_order.append(name)
        pos += 4 + n + _pad(n, 4)
    f.level0 = blob[levels[0][0]: levels[0][0] + levels[0][1]]
    return f


def write(volume, path: os.PathLike | str, encoding: str = "rgba16f") -> Path:
    """Write ``volume`` as a one-level 3D KTX2 texture in ``encoding``, atomically."""
    path = Path(path)
    if encoding not in VK_FORMATS:
        raise OutputError(f"KTX2 encoding must be one of {', '.join(VK_FORMATS)}, not {encoding!r}")
    blob = build(encode_data(volume.data, encoding), encoding,
                 metadata_json(volume_metadata(volume, encoding)))
    with atomic_path(path, suffix=".ktx2") as tmp:
        tmp.write_bytes(blob)
    return path


def read(path: os.PathLike | str):
    """Read a KTX2 file written by :func:`write` back into an :class:`aogpu.AOVolume`."""
    path = Path(path)
    try:
        blob = path.read_bytes()
    except FileNotFoundError:
        raise VolumeFileError(f"volume file not found: {path}") from None
    except OSError as exc:
        raise VolumeFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    f = parse(blob, path)
    encoding = ENCODING_OF_VK.get(f.vk_format)
    if encoding is None:
        raise VolumeFileError(
            f"{path}: KTX2 vkFormat {f.vk_format} is not one aogpu writes "
            f"({', '.join(f'{v} {k}' for k, v in VK_FORMATS.items())})"
        )
    expect = {"typeSize": (f.type_size, ENCODINGS[encoding][0].itemsize), "layerCount": (f.layer_count, 0),
              "faceCount": (f.face_count, 1), "levelCount": (f.level_count, 1),
              "supercompressionScheme": (f.supercompression, 0)}
    for name, (got, want) in expect.items():
        if got != want:
            raise VolumeFileError(f"{path}: KTX2 {name} is {got}, an aogpu volume has {want}")
    if f.dfd != build_dfd(encoding):
        raise VolumeFileError(f"{path}: KTX2 data format descriptor does not describe plain {encoding} texels")
    if METADATA_KEY not in f.kvd:
        raise VolumeFileError(f"{path} is a KTX2 texture but not an aogpu volume (no {METADATA_KEY!r} key)")
    meta = parse_metadata(path, f.kvd[METADATA_KEY].rstrip(b"\0"))
    if meta["encoding"]["name"] != encoding:
        raise VolumeFileError(f"{path}: metadata says {meta['encoding']['name']}, vkFormat says {encoding}")
    if [f.width, f.height, f.depth] != [int(v) for v in meta.get("resolution", [])]:
        raise VolumeFileError(f"{path}: KTX2 size {f.width}x{f.height}x{f.depth} differs from the metadata")
    expected = f.width * f.height * f.depth * texel_size(encoding)
    if len(f.level0) != expected or f.levels[0][2] != expected:
        raise VolumeFileError(f"{path}: KTX2 level 0 holds {len(f.level0)} bytes, expected {expected}")
    dtype = ENCODINGS[encoding][0].newbyteorder("<")
    stored = np.frombuffer(f.level0, dtype=dtype).reshape(f.depth, f.height, f.width, 4).astype(
        ENCODINGS[encoding][0])
    return volume_from(path, meta, stored)


def metadata(path: os.PathLike | str) -> dict:
    """The aogpu metadata of a KTX2 file, parsed."""
    f = parse(Path(path).read_bytes(), path)
    return json.loads(f.kvd[METADATA_KEY].rstrip(b"\0").decode("utf-8"))
