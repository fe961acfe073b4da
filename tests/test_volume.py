"""AOVolume files: round trips, and clear errors for anything that is not ours."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import aogpu
from aogpu import AOVolume, OutputError, VolumeFileError


def small_volume(rng) -> AOVolume:
    w = rng.uniform(0, 1, (3, 4, 5)).astype(np.float32)
    d = rng.normal(size=(3, 4, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    data = np.concatenate([d * w[..., None] * 0.99, w[..., None]], axis=-1).astype(np.float32)
    return AOVolume(data=data, bounds=np.array([[0, 0, 0], [5, 4, 3.0]]), settings={"method": "test"},
                    octants=rng.uniform(0, 1, (8, 3, 4, 5)).astype(np.float32), timings={"total": 0.1})


def test_round_trip(tmp_path, rng):
    vol = small_volume(rng)
    path = vol.save(tmp_path / "v.npz")
    back = aogpu.load(path)
    np.testing.assert_array_equal(back.data, vol.data)
    np.testing.assert_array_equal(back.octants, vol.octants)
    np.testing.assert_array_equal(back.bounds, vol.bounds)
    assert back.resolution == (5, 4, 3) and back.settings == vol.settings
    assert [p.name for p in tmp_path.iterdir()] == ["v.npz"]  # no temporary left behind


def test_baked_volume_round_trip(tmp_path, ctx):
    import trimesh

    vol = aogpu.bake(trimesh.creation.box(), 8, context=ctx)
    back = aogpu.load(vol.save(tmp_path / "box.npz"))
    np.testing.assert_array_equal(back.data, vol.data)
    assert back.settings["method"] == "gpu-sweep" and back.settings["faces"] == 12


def rewrite(path, **arrays):
    np.savez(path, **arrays)


def test_truncated_file(tmp_path, rng):
    path = small_volume(rng).save(tmp_path / "v.npz")
    blob = path.read_bytes()
    for cut in (10, len(blob) // 2, len(blob) - 5):
        path.write_bytes(blob[:cut])
        with pytest.raises(VolumeFileError):
            aogpu.load(path)


def test_foreign_files(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    with pytest.raises(VolumeFileError, match="not a readable aogpu volume"):
        aogpu.load(text)
    other = tmp_path / "other.npz"
    rewrite(other, weights=np.zeros(3))
    with pytest.raises(VolumeFileError, match="not an aogpu volume"):
        aogpu.load(other)
    with pytest.raises(VolumeFileError, match="not found"):
        aogpu.load(tmp_path / "missing.npz")


def test_pickled_payload_is_refused(tmp_path):
    path = tmp_path / "pickle.npz"
    np.savez(path, meta=np.array([{"format": "aogpu-volume"}], dtype=object), data=np.zeros(1))
    with pytest.raises(VolumeFileError):
        aogpu.load(path)


def meta_bytes(meta: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)


def test_other_version_and_edited_metadata(tmp_path, rng):
    vol = small_volume(rng)
    good = {"format": "aogpu-volume", "version": 1, "bounds": vol.bounds.tolist(), "resolution": [5, 4, 3],
            "encoding": {"name": "rgba32f"}}
    path = tmp_path / "v.npz"
    rewrite(path, meta=meta_bytes(dict(good, version=99)), data=vol.data)
    with pytest.raises(VolumeFileError, match="version 99"):
        aogpu.load(path)
    rewrite(path, meta=np.frombuffer(b"{not json", dtype=np.uint8), data=vol.data)
    with pytest.raises(VolumeFileError, match="not valid JSON"):
        aogpu.load(path)
    rewrite(path, meta=meta_bytes(dict(good, resolution=[5, 4, 4])), data=vol.data)
    with pytest.raises(VolumeFileError, match=r"has shape \(3, 4, 5, 4\), expected \(4, 4, 5, 4\)"):
        aogpu.load(path)
    rewrite(path, meta=meta_bytes(dict(good, bounds=[[0, 0, 0], [0, 1, 1]])), data=vol.data)
    with pytest.raises(VolumeFileError, match="invalid bounds"):
        aogpu.load(path)
    bad = vol.data.copy()
    bad[0, 0, 0, 3] = 2.0
    rewrite(path, meta=meta_bytes(good), data=bad)
    with pytest.raises(VolumeFileError, match="outside"):
        aogpu.load(path)
    bad[0, 0, 0, 3] = np.nan
    rewrite(path, meta=meta_bytes(good), data=bad)
    with pytest.raises(VolumeFileError, match="NaN"):
        aogpu.load(path)


def test_failed_save_leaves_nothing_and_keeps_old_file(tmp_path, rng, monkeypatch):
    vol = small_volume(rng)
    path = vol.save(tmp_path / "v.npz")
    before = path.read_bytes()

    def explode(*args, **kwargs):
        raise OSError("disk full")
    monkeypatch.setattr(np, "savez", explode)
    with pytest.raises(OutputError, match="disk full"):
        vol.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["v.npz"]
    with pytest.raises(OutputError, match="does not exist"):
        vol.save(tmp_path / "no" / "such" / "dir.npz")


def test_zip_with_extra_members_is_refused(tmp_path, rng):
    path = small_volume(rng).save(tmp_path / "v.npz")
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("readme.txt", "extra")
    with pytest.raises(VolumeFileError, match="unexpected member 'readme.txt'"):
        aogpu.load(path)


def test_saved_files_get_the_usual_permissions(tmp_path, rng):
    import os
    import stat

    path = small_volume(rng).save(tmp_path / "v.npz")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
