"""The single-thread C sweep (``native_sweep.c``), compiled on first use with the system's
C compiler; ``None`` where there is none (the benchmark then says so)."""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Callable, Optional

import numpy as np

_SOURCE = Path(__file__).with_name("native_sweep.c")


def _cache_dir() -> Path:
    base = os.environ.get("AOGPU_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "aogpu")
    return Path(base) / "native"


@lru_cache(maxsize=1)
def native_sweep() -> Optional[Callable[[np.ndarray], np.ndarray]]:
    """A function seeds (8, nz, ny, nx) float32 -> swept values, or None without a compiler."""
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return None
    source = _SOURCE.read_bytes()
    tag = hashlib.sha256(source + cc.encode()).hexdigest()[:16]
    lib_path = _cache_dir() / f"native_sweep_{tag}.so"
    if not lib_path.exists():
        lib_path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib_path.parent) as tmp:
            out = Path(tmp) / "lib.so"
            r = subprocess.run([cc, "-O3", "-march=native", "-shared", "-fPIC", str(_SOURCE), "-o", str(out)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                return None
            os.replace(out, lib_path)
    lib = ctypes.CDLL(str(lib_path))
    fn = lib.aogpu_native_sweep
    fn.restype = None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]

    def run(seeds: np.ndarray) -> np.ndarray:
        s = np.ascontiguousarray(seeds, dtype=np.float32)
        out = np.empty_like(s)
        _, nz, ny, nx = s.shape
        fn(s.ctypes.data, out.ctypes.data, nx, ny, nz)
        return out

    return run
