"""Bake cache: an unchanged mesh with unchanged settings is not baked again.

Keyed by :meth:`aogpu.options.BakeOptions.key`: the mesh's content digest and every setting
that changes the result (grid bounds and shape, seeding, combine function). In memory (LRU), optionally backed by a folder of
``.npz`` volumes. Methods that only change speed (voxelisation and sweep layouts, skipping)
give identical results and are not part of the key.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from pathlib import Path
from typing import Optional

from .errors import VolumeFileError
from .volume import AOVolume, load


class BakeCache:
    """LRU of baked volumes; ``directory`` also keeps them on disk across processes."""

    def __init__(self, max_items: int = 64, directory: Optional[os.PathLike | str] = None) -> None:
        self.max_items = max_items
        self.directory = Path(directory) if directory is not None else None
        self._items: OrderedDict[str, AOVolume] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> Optional[AOVolume]:
        vol = self._items.get(key)
        if vol is None and self.directory is not None:
            path = self.directory / f"{key}.npz"
            if path.is_file():
                try:
                    vol = load(path)
                except VolumeFileError:
                    vol = None  # a damaged cache entry is simply baked again
        if vol is None:
            self.misses += 1
            return None
        self.hits += 1
        self._remember(key, vol)
        return _copy(vol)

    def put(self, key: str, volume: AOVolume) -> None:
        self._remember(key, _copy(volume))
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            volume.save(self.directory / f"{key}.npz")

    def _remember(self, key: str, volume: AOVolume) -> None:
        self._items[key] = volume
        self._items.move_to_end(key)
        while len(self._items) > self.max_items:
            self._items.popitem(last=False)


def _copy(v: AOVolume) -> AOVolume:
    # Callers may edit what they get; the cache keeps its own arrays.
    return AOVolume(data=v.data.copy(), bounds=v.bounds.copy(), settings=dict(v.settings),
                    octants=None if v.octants is None else v.octants.copy(), timings=dict(v.timings))
