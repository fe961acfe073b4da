"""Batch bakes: many meshes on one context, the next one loading while the current one bakes.

``bake_many(sources, ...)`` yields one :class:`BatchResult` per source, in order. A source
that fails to load or bake (any :class:`~aogpu.errors.AogpuError`) yields a result with
``error`` set and the batch goes on. ``expand_inputs`` turns command-line inputs (files,
glob patterns, folders) into the mesh files they name.
"""

from __future__ import annotations

import glob
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional, Sequence, Union

from .bake import bake
from .cache import BakeCache
from .errors import AogpuError, MeshError
from .gl.context import Context, default_context
from .grid import Resolution
from .mesh import Mesh, MeshSource, load_mesh
from .options import BakeOptions
from .volume import AOVolume

#: File extensions a folder given as input is searched for (what trimesh reads as meshes).
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


@dataclass
class BatchResult:
    """One source of a batch: its ``volume``, or the ``error`` that stopped it.

    ``load_seconds`` is the time the main thread waited for the mesh (0 when the worker had
    it ready), ``seconds`` the wall time from that wait to the end of the bake.
    """

    source: Any
    volume: Optional[AOVolume] = None
    error: Optional[AogpuError] = None
    load_seconds: float = 0.0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None


def _load(source: MeshSource) -> Mesh:
    return load_mesh(source)


def bake_many(sources: Iterable[MeshSource], options: Union[BakeOptions, Resolution, None] = None, *,
              context: Optional[Context] = None, cache: Optional[BakeCache] = None,
              **overrides: Any) -> Iterator[BatchResult]:
    """Bake each source with the same settings on one context (arguments as :func:`aogpu.bake`).

    While the GPU bakes source ``i``, a worker thread loads and validates source ``i + 1``
    (file parsing and numpy work, no GL). Results come in order. An interrupt
    (``KeyboardInterrupt``) propagates at once; the results yielded before it stand.
    """
    opts = BakeOptions.resolve(options, **overrides)
    ctx = context or default_context()
    items = list(sources)
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="aogpu-load")
    try:
        pending: Optional[Future] = pool.submit(_load, items[0]) if items else None
        for i, source in enumerate(items):
            start = time.perf_counter()
            future, pending = pending, (pool.submit(_load, items[i + 1]) if i + 1 < len(items) else None)
            try:
                mesh = future.result()
            except AogpuError as exc:
                yield BatchResult(source, error=exc, load_seconds=time.perf_counter() - start,
                                  seconds=time.perf_counter() - start)
                continue
            loaded = time.perf_counter() - start
            try:
                volume = bake(mesh, opts, context=ctx, cache=cache)
            except AogpuError as exc:
                yield BatchResult(source, error=exc, load_seconds=loaded, seconds=time.perf_counter() - start)
                continue
            yield BatchResult(source, volume=volume, load_seconds=loaded, seconds=time.perf_counter() - start)
    finally:
        # Don't wait for a load in flight (an interrupt should stop the batch now); it
        # finishes on its own and is dropped.
        pool.shutdown(wait=False, cancel_futures=True)


def expand_inputs(inputs: Sequence[str]) -> tuple[list[Path], list[tuple[str, MeshError]]]:
    """Files named by ``inputs``: a file as is, a folder's mesh files (sorted, not recursive),
    a glob pattern's matches (sorted; ``**`` recurses). Returns the files, and per input that
    names none an error to report."""
    files: list[Path] = []
    missing: list[tuple[str, MeshError]] = []
    for text in inputs:
        path = Path(text)
        if glob.has_magic(text):
            matches = sorted(Path(m) for m in glob.glob(text, recursive=True) if Path(m).is_file())
            if not matches:
                missing.append((text, MeshError(f"no file matches {text}")))
            files.extend(matches)
        elif path.is_dir():
            found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in MESH_EXTENSIONS)
            if not found:
                missing.append((text, MeshError(f"folder {text} holds no mesh files ({', '.join(MESH_EXTENSIONS)})")))
            files.extend(found)
        else:
            files.append(path)  # a missing file fails on its own line when loaded
    return files, missing
