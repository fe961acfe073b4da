"""How much memory a bake needs, and the budget it must fit in."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import GridError
from .grid import N_OCTANTS, Resolution, parse_resolution
from . import solid_angle

#: Memory a bake may use unless told otherwise (``memory_budget=`` or ``$AOGPU_MEMORY_BUDGET``).
DEFAULT_MEMORY_BUDGET = 4 << 30

#: GPU bytes per cell: seeds (8 x u32, a buffer and, during the sweep, its copy in an octant
#: texture), coverage (u32), swept values (8 x f32, an octant texture), the encoded RGBA32F texels.
DEVICE_BYTES_PER_CELL = 2 * 4 * N_OCTANTS + 4 + 4 * N_OCTANTS + 16
#: GPU bytes per cell of the voxeliser's output: seeds (8 x u32) and coverage (u32).
VOXELISED_BYTES_PER_CELL = 4 * N_OCTANTS + 4
#: Bytes per cell of the sweep's largest storage buffer: the seeds (the swept values are a
#: texture, :mod:`aogpu.gl.octants`).
LARGEST_BUFFER_BYTES_PER_CELL = 4 * N_OCTANTS
#: Host bytes per cell at the readback peak: the volume's array, read straight into it.
HOST_BYTES_PER_CELL = 16
#: Extra host bytes per cell with ``keep_octants``: the swept texture's bytes and, when the
#: octants are not stacked along z, their transposed copy (:mod:`aogpu.gl.octants`).
HOST_OCTANT_BYTES_PER_CELL = 2 * 4 * N_OCTANTS

#: Extra GPU bytes per cell with ``distance``: the propagation's 8 packed cells (an octant
#: texture), seed distance and triangle, nearest cell, best and refined triangle, winding, its
#: row counts, the field (4 bytes each), and the images of the coverage (1 byte) and the seed
#: triangles (4) that the propagation and the resolve read.
DEVICE_DISTANCE_BYTES_PER_CELL = 4 * N_OCTANTS + 4 * 9 + 1 + 4
#: Extra host bytes per cell with ``distance``: the field's array.
HOST_DISTANCE_BYTES_PER_CELL = 4

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


@dataclass(frozen=True)
class MemoryEstimate:
    """Peak bytes a GPU bake needs: ``device`` (buffers and textures) and ``host`` (readback)."""

    device: int
    host: int
    largest_buffer: int  # bytes of the biggest single shader storage buffer

    @property
    def total(self) -> int:
        return self.device + self.host


def estimate_memory(resolution: Resolution, n_vertices: int = 0, n_faces: int = 0,
                    keep_octants: bool = False) -> MemoryEstimate:
    """Bytes a bake of this size needs at its peak, from the buffers the stages allocate."""
    nx, ny, nz = parse_resolution(resolution)
    cells = nx * ny * nz
    mesh = 12 * int(n_vertices) + 4 * 3 * int(n_faces) + 12 * int(n_faces)  # vbo, ibo, normals
    host = HOST_BYTES_PER_CELL * cells + (HOST_OCTANT_BYTES_PER_CELL * cells if keep_octants else 0)
    device = DEVICE_BYTES_PER_CELL * cells + mesh
    return MemoryEstimate(device=device, host=host,
                          largest_buffer=LARGEST_BUFFER_BYTES_PER_CELL * cells)


def with_solid_angle(need: MemoryEstimate, resolution: Resolution, voxelised: bool = False) -> MemoryEstimate:
    """``need`` with ``propagation="solid-angle"``'s buffers in place of the sweep's; with
    ``voxelised`` (a distance field too) also the voxeliser's seeds and coverage, which the
    distance stage grows from while the propagation's buffers are still held."""
    nx, ny, nz = parse_resolution(resolution)
    cells = nx * ny * nz
    per_cell = solid_angle.DEVICE_BYTES_PER_CELL - DEVICE_BYTES_PER_CELL
    if voxelised:
        per_cell += VOXELISED_BYTES_PER_CELL
    device = need.device + per_cell * cells
    return MemoryEstimate(device=device, host=need.host, largest_buffer=solid_angle.PART_BYTES * cells)


def with_distance(need: MemoryEstimate, resolution: Resolution, n_faces: int = 0) -> MemoryEstimate:
    """``need`` plus what the distance stage adds (``distance=True``)."""
    nx, ny, nz = parse_resolution(resolution)
    cells = nx * ny * nz
    # metric triangles, the columns layout and the winding rows: a few vec4 per face
    extra = DEVICE_DISTANCE_BYTES_PER_CELL * cells + 4 * 36 * int(n_faces)
    return MemoryEstimate(device=need.device + extra, host=need.host + HOST_DISTANCE_BYTES_PER_CELL * cells,
                          largest_buffer=need.largest_buffer)  # its 8 packed cells a cell: a texture


def parse_memory_budget(value: object) -> int:
    """A budget in bytes from an int or a string such as ``"512M"``, ``"4GiB"`` (powers of 1024)."""
    if isinstance(value, (bool, np.bool_)):
        raise GridError(f"memory budget must be a number of bytes such as 4G, not {value!r}")
    if isinstance(value, (int, np.integer)):
        number = int(value)
    else:
        text = str(value).strip().upper().removesuffix("B").removesuffix("I")
        unit = text[-1] if text and text[-1] in _UNITS else ""
        try:
            number = int(float(text.removesuffix(unit) if unit else text) * _UNITS[unit])
        except (ValueError, OverflowError):
            raise GridError(
                f"memory budget must be a number of bytes such as 4G or 512M, not {value!r}"
            ) from None
    if number <= 0:
        raise GridError(f"memory budget must be positive, got {value!r}")
    return number


def format_bytes(n: int) -> str:
    """``n`` bytes as a short human string (binary units)."""
    for name, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {name}"
    return f"{n} B"


def resolve_budget(memory_budget: Optional[object] = None) -> int:
    """The budget in bytes: the argument, else ``$AOGPU_MEMORY_BUDGET``, else the default."""
    value = memory_budget if memory_budget is not None else os.environ.get("AOGPU_MEMORY_BUDGET")
    if value is None or (isinstance(value, str) and not value.strip()):
        return DEFAULT_MEMORY_BUDGET
    return parse_memory_budget(value)
