"""Dispatch sizes within GL's guaranteed limits, shared by every compute stage."""

from __future__ import annotations

import moderngl

from .context import Context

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


#: The storage-buffer binding :func:`indirect_args` writes the dispatch's work groups to.
ARGS_BINDING = 6


def indirect_args(ctx: Context, listed: moderngl.Buffer, list_binding: int, args: moderngl.Buffer,
                  z_groups: int = 1) -> None:
    """Fill ``args`` (16 bytes) with the work groups of an indirect dispatch over a list built
    on the GPU, whose count is the first uint of ``listed``, without reading it back: groups of
    64 entries on x and y, ``z_groups`` on z (``shaders/bake/list_dispatch.comp``). ``listed``
    is left bound at ``list_binding`` and ``args`` at :data:`ARGS_BINDING`; run the dispatch
    with ``shader.run_indirect(args)`` after binding the pass's own buffers."""
    shader = ctx.compute("bake/list_dispatch.comp", {"LIST_BINDING": list_binding, "ARGS_BINDING": ARGS_BINDING})
    shader["u_z_groups"].value = int(z_groups)
    listed.bind_to_storage_buffer(list_binding)
    args.bind_to_storage_buffer(ARGS_BINDING)
    shader.run(1, 1, 1)
    ctx.gl.memory_barrier()  # the indirect dispatch reads the args (command barrier)
