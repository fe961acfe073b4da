"""Native helpers compiled on first use with the system's C compiler: the single-thread C
sweep (``native_sweep.c``) and the exact point-to-mesh distance of the distance benchmark's
ground truth (``native_distance.c``); ``None`` where there is no compiler (the benchmark then
says so)."""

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


def _compile(source_path: Path, name: str) -> Optional[ctypes.CDLL]:
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return None
    source = source_path.read_bytes()
    tag = hashlib.sha256(source + cc.encode()).hexdigest()[:16]
    lib_path = _cache_dir() / f"{name}_{tag}.so"
    if not lib_path.exists():
        lib_path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib_path.parent) as tmp:
            out = Path(tmp) / "lib.so"
            r = subprocess.run([cc, "-O3", "-march=native", "-shared", "-fPIC", str(source_path), "-o", str(out),
                                "-lm"], capture_output=True, text=True)
            if r.returncode != 0:
                return None
            os.replace(out, lib_path)
    return ctypes.CDLL(str(lib_path))


@lru_cache(maxsize=1)
def native_distance() -> Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]]:
    """A function (triangles (F, 3, 3), points (N, 3)) -> exact unsigned distance (N,) float64,
    or None without a compiler."""
    lib = _compile(Path(__file__).with_name("native_distance.c"), "native_distance")
    if lib is None:
        return None
    fn = lib.aogpu_native_distance
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p]

    def run(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
        t = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 9)
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.empty(len(p))
        if fn(t.ctypes.data, len(t), p.ctypes.data, len(p), out.ctypes.data) != 0:
            raise MemoryError("native_distance: out of memory")
        return out

    return run


@lru_cache(maxsize=1)
def native_sweep() -> Optional[Callable[[np.ndarray], np.ndarray]]:
    """A function seeds (8, nz, ny, nx) float32 -> swept values, or None without a compiler."""
    lib = _compile(_SOURCE, "native_sweep")
    if lib is None:
        return None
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
