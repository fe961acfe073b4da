"""Dispatch sizes within GL's guaranteed limits, shared by every compute stage."""

from __future__ import annotations

#: Work groups GL guarantees on each dispatch axis (GL_MAX_COMPUTE_WORK_GROUP_COUNT).
MAX_GROUPS_PER_AXIS = 65535


def dispatch_2d(groups: int) -> tuple[int, int, int]:
    """``(x, y, 1)`` work groups covering ``groups`` with no axis above 65535.

    A 1D dispatch of more groups fails with GL_INVALID_VALUE and runs nothing: the encode of a
    256^3 grid (262144 groups of 64) wrote no texel at all. Shaders flatten the index as
    ``x + y * num_groups_x * local_size`` and skip the overhang.
    """
    x = min(max(groups, 1), MAX_GROUPS_PER_AXIS)
    return x, -(-groups // x), 1


def groups_for(invocations: int, local_size: int = 64) -> tuple[int, int, int]:
    """:func:`dispatch_2d` for ``invocations`` in work groups of ``local_size``."""
    return dispatch_2d(-(-invocations // local_size))


#: Work-group shape (x, y, z) of the per-cell passes, as ``shaders/bake/cell_group.glsl``.
CELL_GROUP = (8, 4, 2)


def cell_groups(resolution: tuple[int, int, int]) -> tuple[int, int, int]:
    """Work groups of :data:`CELL_GROUP` covering a grid of ``resolution`` (nx, ny, nz) cells."""
    return tuple(-(-int(n) // g) for n, g in zip(resolution, CELL_GROUP))
