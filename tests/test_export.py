"""Export formats: KTX2 byte layout against the KTX 2.0 specification, and round trips of
every format (npz, KTX2, OpenEXR, raw + JSON) with clear errors for damaged or foreign files."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import aogpu
from aogpu import AOVolume, OutputError, VolumeFileError
from aogpu.encode import pack_rgba16f, pack_rgba8, unpack_rgba8
from aogpu.export import FORMATS, ktx2, metadata, read, write


def random_volume(rng, shape=(3, 4, 5)) -> AOVolume:
    w = rng.uniform(0, 1, shape).astype(np.float32)
    w.flat[0] = 0.0  # an empty cell: its xyz is 0 and RGBA8 stores it as 128
    d = rng.normal(size=shape + (3,))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    lengths = rng.uniform(0, 1, shape)[..., None]
    data = np.concatenate([d * w[..., None] * lengths, w[..., None]], axis=-1).astype(np.float32)
    nz, ny, nx = shape
    return AOVolume(data=data, bounds=np.array([[-1.0, 0.0, 2.0], [nx - 1.0, ny, nz + 2.5]]),
                    settings={"method": "test", "combine": "willmott", "eps": 0.5}, timings={"total": 0.1})


ENC_FORMATS = [(ext, enc) for ext, (encs, _) in FORMATS.items() for enc in encs]


# --- KTX2 layout, field by field ------------------------------------------------------------

@pytest.mark.parametrize("encoding,vk,type_size,texel", [
    ("rgba8", 37, 1, 4), ("rgba16f", 97, 2, 8), ("rgba32f", 109, 4, 16)])
def test_ktx2_layout_follows_the_specification(tmp_path, rng, encoding, vk, type_size, texel):
    vol = random_volume(rng)
    path = write(vol, tmp_path / "v.ktx2", encoding)
    blob = path.read_bytes()
    # Identifier: «KTX 20»\r\n\x1A\n
    assert blob[:12] == bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
    (vk_format, t_size, width, height, depth, layers, faces, levels, scheme) = struct.unpack_from("<9I", blob, 12)
    assert (vk_format, t_size) == (vk, type_size)  # typeSize = size of the component type
    assert (width, height, depth) == (5, 4, 3)       # pixelDepth > 0: a 3D texture
    assert (layers, faces, levels, scheme) == (0, 1, 1, 0)  # not an array, 1 face, 1 level, no supercompression
    dfd_off, dfd_len, kvd_off, kvd_len = struct.unpack_from("<4I", blob, 48)
    sgd_off, sgd_len = struct.unpack_from("<2Q", blob, 64)
    assert (sgd_off, sgd_len) == (0, 0)              # no supercompression global data
    level_off, level_len, level_unc = struct.unpack_from("<3Q", blob, 80)
    # DFD right after the one-entry level index; offsets 4-aligned; kvd right after the DFD.
    assert dfd_off == 80 + 24 and dfd_off % 4 == 0
    assert kvd_off == dfd_off + dfd_len and kvd_off % 4 == 0

    # Data format descriptor: dfdTotalSize, then one basic block (KDF 1.3) with 4 samples.
    (total,) = struct.unpack_from("<I", blob, dfd_off)
    assert total == dfd_len == 4 + 24 + 4 * 16
    w0, w1, w2, w3, w4, w5 = struct.unpack_from("<6I", blob, dfd_off + 4)
    assert w0 & 0x1FFFF == 0 and w0 >> 17 == 0       # vendorId KHRONOS, descriptorType BASICFORMAT
    assert w1 & 0xFFFF == 2 and w1 >> 16 == 24 + 4 * 16  # versionNumber 1.3, descriptorBlockSize
    assert w2 & 0xFF == 1                            # colorModel RGBSDA
    assert (w2 >> 8) & 0xFF == 1                     # colorPrimaries BT709
    assert (w2 >> 16) & 0xFF == 1                    # transferFunction LINEAR: sRGB off
    assert w2 >> 24 == 0                             # flags: straight alpha
    assert w3 == 0                                   # texel block 1x1x1x1 (stored as size - 1)
    assert w4 & 0xFF == texel and w4 >> 8 == 0 and w5 == 0  # bytesPlane0 = texel size, others 0
    for i, channel in enumerate((0, 1, 2, 15)):      # R, G, B, then A (RGBSDA alpha = 15)
        s0, s1, lower, upper = struct.unpack_from("<4I", blob, dfd_off + 4 + 24 + 16 * i)
        bits = 8 * type_size
        assert s0 & 0xFFFF == i * bits               # bitOffset
        assert (s0 >> 16) & 0xFF == bits - 1         # bitLength (stored as bits - 1)
        assert s1 == 0                               # samplePosition 0
        if encoding == "rgba8":
            assert s0 >> 24 == channel and (lower, upper) == (0, 255)
        else:                                        # FLOAT | SIGNED qualifiers; range -1.0 .. 1.0
            assert s0 >> 24 == channel | 0x80 | 0x40
            assert struct.unpack("<2f", struct.pack("<2I", lower, upper)) == (-1.0, 1.0)

    # Key/value data: sorted by key bytes, each entry's value padded to 4, padding zeroed.
    pos, keys = kvd_off, []
    while pos < kvd_off + kvd_len:
        (n,) = struct.unpack_from("<I", blob, pos)
        entry = blob[pos + 4: pos + 4 + n]
        key, value = entry.split(b"\0", 1)
        keys.append(key)
        assert value.endswith(b"\0")                 # string values NUL-terminated
        pad = (-n) % 4
        assert blob[pos + 4 + n: pos + 4 + n + pad] == b"\0" * pad
        pos += 4 + n + pad
    assert pos == kvd_off + kvd_len                  # kvdByteLength includes the last padding
    assert keys == sorted(keys) and keys == [b"KTXwriter", b"aogpu.volume"]

    # Level 0: aligned to lcm(texel size, 4), zero padding before it, exact size, file ends there.
    assert level_off % np.lcm(texel, 4) == 0
    assert blob[kvd_off + kvd_len: level_off] == b"\0" * (level_off - kvd_off - kvd_len)
    assert level_len == level_unc == 5 * 4 * 3 * texel
    assert level_off + level_len == len(blob)
    # Texel (x, y, z) sits at ((z * height + y) * width + x) * texel_size, little-endian.
    stored = metadata.encode_data(vol.data, encoding)
    x, y, z = 4, 1, 2
    at = level_off + ((z * 4 + y) * 5 + x) * texel
    dtype = metadata.ENCODINGS[encoding][0].newbyteorder("<")
    np.testing.assert_array_equal(np.frombuffer(blob[at: at + texel], dtype=dtype), stored[z, y, x])


def test_ktx2_metadata_key_holds_the_shared_metadata(tmp_path, rng):
    vol = random_volume(rng)
    meta = ktx2.metadata(write(vol, tmp_path / "v.ktx2", "rgba8"))
    assert meta == json.loads(json.dumps(metadata.volume_metadata(vol, "rgba8")))
    assert meta["encoding"]["scale"] == [2, 2, 2, 1] and meta["encoding"]["bias"] == [-1, -1, -1, 0]


# --- round trips ----------------------------------------------------------------------------

@pytest.mark.parametrize("ext,encoding", ENC_FORMATS)
def test_round_trip(tmp_path, rng, ext, encoding):
    vol = random_volume(rng)
    path = write(vol, tmp_path / f"v{ext}", encoding)
    back = aogpu.load(path)
    assert back.resolution == vol.resolution
    np.testing.assert_array_equal(back.bounds, vol.bounds)
    assert back.settings == vol.settings and back.timings == vol.timings
    assert back.data.dtype == np.float32
    if encoding == "rgba32f":
        np.testing.assert_array_equal(back.data, vol.data)             # exact
    elif encoding == "rgba16f":
        np.testing.assert_array_equal(back.data, pack_rgba16f(vol.data).astype(np.float32))  # exact halves
        np.testing.assert_allclose(back.data, vol.data, rtol=2 ** -11, atol=2 ** -24)
    else:
        np.testing.assert_array_equal(back.data, unpack_rgba8(pack_rgba8(vol.data)))
        err = np.abs(back.data - vol.data)
        assert err[..., :3].max() <= 1 / 255 + 1e-6 and err[..., 3].max() <= 0.5 / 255 + 1e-6  # half a step
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["v.raw", "v.json"] if ext == ".raw" else [f"v{ext}"])          # no temporaries left


@pytest.mark.parametrize("ext", list(FORMATS))
def test_every_format_carries_the_same_metadata(tmp_path, rng, ext):
    vol = random_volume(rng)
    path = write(vol, tmp_path / f"v{ext}")
    if ext == ".npz":
        with np.load(path) as z:
            meta = json.loads(bytes(z["meta"]).decode())
    elif ext == ".ktx2":
        meta = ktx2.metadata(path)
    elif ext == ".exr":
        import OpenEXR
        meta = json.loads(OpenEXR.File(str(path), header_only=True).header()["aogpu.volume"])
    else:
        meta = json.loads(path.with_suffix(".json").read_text())
        for key in ("data_file", "byte_length", "sha256"):
            meta.pop(key)
    expected = json.loads(json.dumps(metadata.volume_metadata(vol, FORMATS[ext][1])))
    assert meta == expected
    for key in ("bounds", "resolution", "axis_order", "encoding", "method", "settings", "aogpu_version",
                "conventions", "version"):
        assert key in meta
    assert meta["conventions"]["texture"] == {"filter": "LINEAR", "wrap": "CLAMP_TO_EDGE", "srgb": False,
                                              "mipmaps": False}


def test_baked_volume_round_trips_through_every_format(tmp_path, ctx):
    import trimesh

    vol = aogpu.bake(trimesh.creation.box(), 8, context=ctx)
    for ext, encoding in ENC_FORMATS:
        back = read(write(vol, tmp_path / f"box-{encoding}{ext}", encoding))
        atol = {"rgba8": 1 / 255 + 1e-6, "rgba16f": 1e-3, "rgba32f": 0.0}[encoding]
        np.testing.assert_allclose(back.data, vol.data, atol=atol, rtol=0)
        assert back.settings["method"] == "gpu-sweep"


# --- refusals ---------------------------------------------------------------------------------

@pytest.mark.parametrize("ext,encoding", [(".npz", "rgba8"), (".exr", "rgba8"), (".npz", "rgba16f")])
def test_encoding_a_format_cannot_hold(tmp_path, rng, ext, encoding):
    with pytest.raises(OutputError, match="hold"):
        write(random_volume(rng), tmp_path / f"v{ext}", encoding)
    assert list(tmp_path.iterdir()) == []


def test_unknown_extension(tmp_path, rng):
    with pytest.raises(OutputError, match="no known volume extension"):
        write(random_volume(rng), tmp_path / "v.png")
    with pytest.raises(VolumeFileError, match="no known volume extension"):
        read(tmp_path / "v.png")


@pytest.mark.parametrize("ext", [".ktx2", ".exr", ".raw"])
def test_truncated_files(tmp_path, rng, ext):
    path = write(random_volume(rng), tmp_path / f"v{ext}")
    blob = path.read_bytes()
    for cut in (0, 10, 60, len(blob) // 2, len(blob) - 1):
        path.write_bytes(blob[:cut])
        with pytest.raises(VolumeFileError):
            read(path)


@pytest.mark.parametrize("ext", [".ktx2", ".exr", ".raw", ".json"])
def test_foreign_and_missing_files(tmp_path, ext):
    path = tmp_path / f"notes{ext}"
    with pytest.raises(VolumeFileError, match="not found"):
        read(path)
    path.write_bytes(b"hello, not a volume")
    if ext == ".raw":
        path.with_suffix(".json").write_text('{"format": "something-else"}')
    with pytest.raises(VolumeFileError):
        read(path)


def test_foreign_ktx2_and_exr(tmp_path, rng):
    import OpenEXR

    vol = random_volume(rng)
    blob = ktx2.build(metadata.encode_data(vol.data, "rgba8"), "rgba8", "{}")
    # A well-formed KTX2 texture whose key/value data has no aogpu key.
    f = ktx2.parse(blob)
    foreign = blob.replace(b"aogpu.volume", b"other.volume")
    (tmp_path / "a.ktx2").write_bytes(foreign)
    with pytest.raises(VolumeFileError, match="not an aogpu volume"):
        read(tmp_path / "a.ktx2")
    assert f.kvd_order == ["KTXwriter", "aogpu.volume"]
    # Another vkFormat (R8G8B8A8_SRGB = 43) in an otherwise intact file.
    good = write(vol, tmp_path / "b.ktx2", "rgba8").read_bytes()
    (tmp_path / "c.ktx2").write_bytes(good[:12] + struct.pack("<I", 43) + good[16:])
    with pytest.raises(VolumeFileError, match="vkFormat 43"):
        read(tmp_path / "c.ktx2")
    # A plain EXR image.
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {"RGBA": np.zeros((4, 4, 4), np.float16)}).write(str(tmp_path / "d.exr"))
    with pytest.raises(VolumeFileError, match="not an aogpu volume"):
        read(tmp_path / "d.exr")


def test_raw_pair_mismatch_and_other_version(tmp_path, rng):
    a = write(random_volume(rng), tmp_path / "a.raw", "rgba8")
    b = write(random_volume(rng), tmp_path / "b.raw", "rgba8")
    a.write_bytes(b.read_bytes())  # same size, other content
    with pytest.raises(VolumeFileError, match="does not match its sidecar"):
        read(a)
    sidecar = json.loads(b.with_suffix(".json").read_text())
    b.with_suffix(".json").write_text(json.dumps(dict(sidecar, version=99)))
    with pytest.raises(VolumeFileError, match="version 99"):
        read(b)
    b.with_suffix(".json").write_text(json.dumps(dict(sidecar, data_file="../elsewhere.raw")))
    with pytest.raises(VolumeFileError, match="beside the sidecar"):
        read(b)


def test_out_of_range_values_are_refused_not_clamped(tmp_path, rng):
    vol = random_volume(rng)
    vol.data[1, 1, 1] = [0.9, 0.0, 0.0, 0.2]   # |xyz| > w
    for ext in (".ktx2", ".exr", ".raw"):
        with pytest.raises(VolumeFileError, match="outside"):
            read(write(vol, tmp_path / f"v{ext}", "rgba16f"))
