"""Coverage-guided fuzzing of the volume loader and the OBJ mesh loader with atheris.

Not collected by pytest (the hypothesis fuzz tests in test_fuzz.py run in CI). Run by hand:

    pip install -e ".[fuzz]"
    python tests/fuzz_atheris.py volume -atheris_runs=200000
    python tests/fuzz_atheris.py obj -max_total_time=60

Any exception other than an aogpu error is a finding: atheris stops and writes the input.
"""

from __future__ import annotations

import io
import json
import sys
import tempfile
from pathlib import Path

import atheris

with atheris.instrument_imports():
    import numpy as np

    import aogpu
    from aogpu.errors import AogpuError

_TMP = Path(tempfile.mkdtemp(prefix="aogpu-fuzz-"))


def _seed_volume() -> bytes:
    data = np.zeros((2, 3, 4, 4), dtype=np.float32)
    data[..., 3] = 0.25
    data[..., 0] = -0.1
    meta = {"format": "aogpu-volume", "version": 1, "axis_order": "zyx",
            "bounds": [[0, 0, 0], [1, 1, 1]], "resolution": [4, 3, 2], "settings": {}, "timings": {}}
    buf = io.BytesIO()
    np.savez(buf, data=data, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    return buf.getvalue()


def fuzz_volume(blob: bytes) -> None:
    path = _TMP / "v.npz"
    path.write_bytes(blob)
    try:
        vol = aogpu.load(path)
    except AogpuError:
        return
    assert np.all(np.isfinite(vol.data))
    assert vol.W.min() >= 0.0 and vol.W.max() <= 1.0


def fuzz_obj(blob: bytes) -> None:
    path = _TMP / "m.obj"
    path.write_bytes(blob)
    try:
        mesh = aogpu.load_mesh(path)
    except AogpuError:
        return
    assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
    assert np.all(np.isfinite(mesh.vertices[mesh.faces]))


def main() -> None:
    target = sys.argv.pop(1) if len(sys.argv) > 1 and not sys.argv[1].startswith("-") else "volume"
    corpus = _TMP / f"corpus-{target}"
    corpus.mkdir(exist_ok=True)
    seed = _seed_volume() if target == "volume" else b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    (corpus / "seed").write_bytes(seed)
    atheris.Setup(sys.argv + [str(corpus)], {"volume": fuzz_volume, "obj": fuzz_obj}[target])
    atheris.Fuzz()


if __name__ == "__main__":
    main()
