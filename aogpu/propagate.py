"""Stage 3, alternative to the sweep (GPU): the solid-angle propagation of :mod:`aogpu.solid_angle`.

``propagation="solid-angle"`` in :func:`aogpu.bake`: the mesh's clipped area per cell
(``solid_angle_seeds.comp``), a pyramid of pooled sums (``solid_angle_pool.comp``) and, per
level, the solid angle of the facing surface through a tap table, upsampled and summed into
the volume texture (``solid_angle_sum.comp``). It replaces voxelise, sweep and encode; the
numpy mirror is :mod:`aogpu.reference.propagate`.
"""

from __future__ import annotations

import moderngl
import numpy as np

from .gl.context import Context
from .gl.dispatch import groups_for
from .grid import PROPAGATIONS, Grid  # noqa: F401  (PROPAGATIONS re-exported)
from .solid_angle import FAR, FIXED_SCALE, NEAR, REG, VEC4_PER_CELL, block_table, level_shapes, top_taps
from .voxelize import MeshUpload


def _groups(shape_zyx: tuple) -> tuple[int, int, int]:
    nz, ny, nx = shape_zyx
    return (nx + 3) // 4, (ny + 3) // 4, (nz + 3) // 4


def _res(shape_zyx: tuple) -> tuple[int, int, int]:
    return int(shape_zyx[2]), int(shape_zyx[1]), int(shape_zyx[0])


def area_sums(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False) -> moderngl.Buffer:
    """Fixed-point clipped-area sums, (cells, 12) uint32 (see ``solid_angle_seeds.comp``);
    ``mesh_gpu`` must be a ``"columns"`` upload."""
    sums = ctx.gl.buffer(reserve=4 * 12 * grid.n_cells)
    sums.clear()
    if mesh_gpu.n_pairs:
        shader = ctx.compute("bake/solid_angle_seeds.comp", {"AO_TWO_SIDED": int(bool(two_sided))})
        shader["u_res"].value = grid.resolution
        shader["u_pairs"].value = mesh_gpu.n_pairs
        shader["u_triangles"].value = mesh_gpu.n_faces
        shader["u_fixed_scale"].value = FIXED_SCALE
        mesh_gpu.buffers["triangles"].bind_to_storage_buffer(2)
        mesh_gpu.buffers["pair_start"].bind_to_storage_buffer(3)
        sums.bind_to_storage_buffer(0)
        shader.run(*groups_for(mesh_gpu.n_pairs))
        ctx.gl.memory_barrier()
    return sums


def pyramid(ctx: Context, grid: Grid, sums: moderngl.Buffer) -> list[moderngl.Buffer]:
    """The pyramid's levels as float buffers of 3 vec4 per cell, level 0 first."""
    shapes = level_shapes(grid.shape)
    shader = ctx.compute("bake/solid_angle_pool.comp")
    shader["u_inv_fixed_scale"].value = 1.0 / FIXED_SCALE
    levels = []
    for i, shape in enumerate(shapes):
        buf = ctx.gl.buffer(reserve=16 * VEC4_PER_CELL * int(np.prod(shape)))
        fine = levels[-1] if levels else buf
        shader["u_from_fixed"].value = 0 if levels else 1
        shader["u_fine_res"].value = _res(shapes[i - 1] if i else shape)
        shader["u_coarse_res"].value = _res(shape)
        fine.bind_to_storage_buffer(0)
        sums.bind_to_storage_buffer(1)
        buf.bind_to_storage_buffer(2)
        shader.run(*_groups(shape))
        ctx.gl.memory_barrier()
        levels.append(buf)
    return levels


def propagate(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False) -> moderngl.Texture3D:
    """The volume texture (RGBA32F, LINEAR, CLAMP_TO_EDGE) of the uploaded (``"columns"``) mesh."""
    sums = area_sums(ctx, grid, mesh_gpu, two_sided)
    try:
        return propagate_sums(ctx, grid, sums)
    finally:
        sums.release()


def propagate_sums(ctx: Context, grid: Grid, sums: moderngl.Buffer) -> moderngl.Texture3D:
    """The volume texture from :func:`area_sums`: pyramid, level sums, encoding."""
    gl = ctx.gl
    shapes = level_shapes(grid.shape)
    cell = np.asarray(grid.cell_size, dtype=np.float64)
    face0 = (cell[1] * cell[2], cell[0] * cell[2], cell[0] * cell[1])
    owned = []
    try:
        levels = pyramid(ctx, grid, sums)
        owned += levels
        tables = {}

        def int4_buffer(rows: np.ndarray) -> moderngl.Buffer:
            padded = np.zeros((max(len(rows), 1), 4), dtype=np.int32)
            padded[:len(rows), :rows.shape[1]] = rows
            buf = gl.buffer(padded.tobytes())
            owned.append(buf)
            return buf

        def table_for(key):
            # Top: every source, no groups. Else the taps grouped by the next level's cells.
            if key not in tables:
                if key[0] == "top":
                    taps_, start = top_taps(shapes[key[1]])
                    tables[key] = (int4_buffer(taps_), start, None, None)
                else:
                    taps_, blocks, block_start = block_table(key[0])
                    tables[key] = (int4_buffer(taps_), np.zeros(9, np.int32), int4_buffer(blocks), block_start)
            return tables[key]

        texture = gl.texture3d(grid.resolution, 4, dtype="f4")
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = texture.repeat_y = texture.repeat_z = False
        acc = None
        acc_shape = None
        top = len(shapes) - 1
        for lvl in range(top, -1, -1):
            kind = 2 if lvl == top else (0 if lvl == 0 else 1)
            ratio = 1 if lvl == 0 else 2
            rec_shape = shapes[lvl - 1] if lvl else shapes[0]
            taps_buf, start, blocks_buf, block_start = table_for(("top", lvl) if kind == 2 else (ratio,))
            acc_mode = 0 if acc is None else (2 if lvl == 0 else 1)
            defines = {"SA_KIND": kind, "SA_ACC": acc_mode, "SA_ENCODE": int(lvl == 0),
                       "SA_BLOCKS": int(blocks_buf is not None)}
            shader = ctx.compute("bake/solid_angle_sum.comp", defines)
            shader["u_src_res"].value = _res(shapes[lvl])
            shader["u_rec_res"].value = _res(rec_shape)
            shader["u_ratio"].value = ratio
            if blocks_buf is None:
                shader["u_tap_start"].value = [int(s) for s in start]
            else:
                shader["u_block_start"].value = [int(s) for s in block_start]
                shader["u_occ_res"].value = _res(shapes[lvl + 1])
                blocks_buf.bind_to_storage_buffer(4)
                levels[lvl + 1].bind_to_storage_buffer(5)
            shader["u_cell"].value = tuple(float(c) for c in cell * 2 ** lvl)
            shader["u_face0"].value = tuple(float(f) for f in face0)
            shader["u_near"].value = NEAR
            shader["u_far"].value = FAR
            shader["u_reg"].value = REG
            if acc is not None:
                shader["u_acc_res"].value = _res(acc_shape)
                acc.bind_to_storage_buffer(2)
            else:
                levels[lvl].bind_to_storage_buffer(2)  # unread; keeps the binding valid
            levels[lvl].bind_to_storage_buffer(0)
            taps_buf.bind_to_storage_buffer(1)
            if lvl == 0:
                texture.bind_to_image(0, read=False, write=True)
                levels[0].bind_to_storage_buffer(3)  # unwritten with SA_ENCODE
            else:
                result = gl.buffer(reserve=16 * 5 * int(np.prod(rec_shape)))
                owned.append(result)
                result.bind_to_storage_buffer(3)
            mod = 2 * ratio if blocks_buf is not None else 2
            shader["u_class_mod"].value = mod
            gx, gy, gz = _groups(tuple(-(-n // mod) for n in rec_shape))
            shader.run(gx, gy, gz * mod ** 3)
            gl.memory_barrier()
            if lvl:
                acc, acc_shape = result, rec_shape
        return texture
    finally:
        for b in owned:
            b.release()
