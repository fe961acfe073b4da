"""Stage 3, alternative to the sweep (GPU): the solid-angle propagation of :mod:`aogpu.solid_angle`.

``propagation="solid-angle"`` in :func:`aogpu.bake`: the mesh's clipped area per cell
(``solid_angle_seeds.comp``), a pyramid of pooled sums that also lists each level's non-empty
cells (``solid_angle_pool.comp``) and, per level from the top down, the solid angle of each
listed cell's surface scattered to the receivers within reach (``solid_angle_scatter.comp``,
an indirect dispatch sized on the GPU, ``gl.dispatch.indirect_args``), composed over the coarser levels'
upsampled result (``solid_angle_compose.comp``); the last composition writes the texture.
It replaces voxelise, sweep and encode; the numpy mirror is :mod:`aogpu.reference.propagate_tensor`
over :mod:`aogpu.reference.propagate`.
"""

from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

from .gl.context import Context
from .gl.dispatch import cell_groups, groups_for, indirect_args
from .grid import PROPAGATIONS, Grid  # noqa: F401  (PROPAGATIONS re-exported)
from .solid_angle import (ACC_SCALE, DEVICE_BYTES_PER_CELL, FAR, FIXED_SCALE, NEAR, PART_BYTES, REACH_BLOCK, REG,
                          SCATTER_CHUNK, SEED_WORDS, SPAN_MARGIN, VEC4_PER_CELL, cell_faces, level_shapes,
                          top_offsets)
from .voxelize import MeshUpload, pair_list

#: The stage keeps its working memory on the context for the next bake of the same grid while
#: the grid's whole working set (:data:`aogpu.solid_angle.DEVICE_BYTES_PER_CELL`) is at most
#: this: llvmpipe zero-fills every new buffer, 16-20 ms of a 64^3 bake. Larger grids make and
#: free theirs each bake, so a context holds no more than this after one.
KEEP_WORKING_BYTES = 256 * 2**20


class Working:
    """The stage's buffers and textures for one bake on ``grid``: the context's, under a role
    each (:meth:`Context.scratch`, not to be released by their user), when the grid's working
    set fits :data:`KEEP_WORKING_BYTES`, else made here and freed by :meth:`release`. Their
    contents are undefined: every user clears or overwrites what it reads."""

    def __init__(self, ctx: Context, grid: Grid, keep: bool = True):
        self.ctx = ctx
        self.keep = keep and grid.n_cells * DEVICE_BYTES_PER_CELL <= KEEP_WORKING_BYTES
        self._made: list = []

    def buffer(self, role: str, nbytes: int) -> moderngl.Buffer:
        return self._get(role, ("buffer", int(nbytes)), lambda: self.ctx.gl.buffer(reserve=int(nbytes)))

    def field(self, role: str, shape_zyx: tuple) -> moderngl.Texture3D:
        """One channel group (4 floats) of a level's composed result (:func:`_field_texture`)."""
        return self._get(role, ("field", _res(shape_zyx)), lambda: _field_texture(self.ctx.gl, shape_zyx))

    def _get(self, role: str, key, make):
        if self.keep:
            return self.ctx.scratch("solid-angle " + role, key, make)
        resource = make()
        self._made.append(resource)
        return resource

    def release(self) -> None:
        """Free what was made here (the context keeps its own)."""
        for resource in self._made:
            resource.release()
        self._made.clear()


def sampled_upsampling(ctx: Context) -> bool:
    """Whether the compositions upsample the coarser result with the sampler (``SA_SAMPLED``
    in ``solid_angle_compose.comp``): on software devices, whose filter weighs in fp32 and
    ran 1.5x faster than texel fetches on llvmpipe; GPUs keep 8-bit filter fractions, which
    the fetches' exact weights do not depend on."""
    return ctx.is_software


def _field_texture(gl: moderngl.Context, shape_zyx: tuple) -> moderngl.Texture3D:
    """One channel group (4 floats) of a level's composed result, which the next level's
    composition fetches or samples (trilinear, clamped at the edges: the reference's
    upsampling, :func:`sampled_upsampling`)."""
    tex = gl.texture3d(_res(shape_zyx), 4, dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)  # no mipmaps: complete as it is
    tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    return tex


def _groups(shape_zyx: tuple) -> tuple[int, int, int]:
    """The per-cell work groups (:data:`aogpu.gl.dispatch.CELL_GROUP`) over a level (nz, ny, nx)."""
    return cell_groups(_res(shape_zyx))


def _res(shape_zyx: tuple) -> tuple[int, int, int]:
    return int(shape_zyx[2]), int(shape_zyx[1]), int(shape_zyx[0])


def area_sums(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False,
              working: Optional[Working] = None) -> moderngl.Buffer:
    """Fixed-point sums of the clipped parts, (cells, SEED_WORDS) uint32, two's complement
    (the layout of :data:`aogpu.solid_angle.VEC4_PER_CELL`; ``solid_angle_seeds.comp``);
    ``mesh_gpu`` must be a ``"columns"`` upload. The buffer is the caller's to release, or with
    ``working`` that working memory's."""
    sums = (working.buffer("sums", 4 * SEED_WORDS * grid.n_cells) if working is not None
            else ctx.gl.buffer(reserve=4 * SEED_WORDS * grid.n_cells))
    sums.clear()
    if not mesh_gpu.n_pairs:
        return sums
    clip = pair_list(ctx, mesh_gpu)  # the pairs of the triangles that need clipping
    args = ctx.gl.buffer(reserve=16)
    try:
        mesh_gpu.buffers["triangles"].bind_to_storage_buffer(2)
        mesh_gpu.buffers["pair_start"].bind_to_storage_buffer(3)
        sums.bind_to_storage_buffer(0)
        clip.bind_to_storage_buffer(4)
        for seed_pass in (0, 1):
            shader = ctx.compute("bake/solid_angle_seeds.comp",
                                 {"AO_TWO_SIDED": int(bool(two_sided)), "SA_SEED_PASS": seed_pass})
            shader["u_res"].value = grid.resolution
            shader["u_fixed_scale"].value = FIXED_SCALE
            if seed_pass == 0:
                shader["u_triangles"].value = mesh_gpu.n_faces
                shader.run(*groups_for(mesh_gpu.n_faces))
                ctx.gl.memory_barrier()
                indirect_args(ctx, clip, 4, args)
            else:
                shader.run_indirect(args)
                ctx.gl.memory_barrier()
    finally:
        clip.release()
        args.release()
    return sums


def pyramid(ctx: Context, grid: Grid, sums: moderngl.Buffer,
            working: Working) -> tuple[list[moderngl.Buffer], list[moderngl.Buffer]]:
    """The pyramid's levels, level 0 first, and each level's list of non-empty cells (a uint
    count, then the cells' flat indices). Level 0 is ``sums`` itself, in fixed point; the
    others are float buffers of VEC4_PER_CELL vec4 per cell. All but ``sums`` are ``working``'s."""
    shapes = level_shapes(grid.shape)
    shader = ctx.compute("bake/solid_angle_pool.comp")
    shader["u_inv_fixed_scale"].value = 1.0 / FIXED_SCALE
    levels, lists = [sums], []
    for i, shape in enumerate(shapes):
        cells = int(np.prod(shape))
        listed = working.buffer(f"list {i}", 4 * (1 + cells))
        lists.append(listed)
        listed.write(np.zeros(1, dtype=np.uint32).tobytes())  # the count; cells follow
        if i == 0 and len(shapes) > 1:
            continue  # level 1's pass lists level 0's cells as it reads them
        if i:  # every cell is written
            levels.append(working.buffer(f"level {i}", 16 * VEC4_PER_CELL * cells))
        levels[i].bind_to_storage_buffer(2)          # unwritten at level 0
        levels[max(i - 1, 0)].bind_to_storage_buffer(0)  # read from level 2 on
        sums.bind_to_storage_buffer(1)               # read at levels 0 and 1
        lists[0].bind_to_storage_buffer(4)           # appended to at level 1
        shader["u_mode"].value = min(i, 2)
        shader["u_fine_res"].value = _res(shapes[i - 1] if i else shape)
        shader["u_coarse_res"].value = _res(shape)
        listed.bind_to_storage_buffer(3)
        shader.run(*_groups(shape))
        ctx.gl.memory_barrier()
    return levels, lists


def propagate(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False) -> moderngl.Texture3D:
    """The volume texture (RGBA32F, LINEAR, CLAMP_TO_EDGE) of the uploaded (``"columns"``) mesh."""
    working = Working(ctx, grid)
    try:
        return propagate_sums(ctx, grid, area_sums(ctx, grid, mesh_gpu, two_sided, working), working)
    finally:
        working.release()


def propagate_sums(ctx: Context, grid: Grid, sums: moderngl.Buffer,
                   working: Optional[Working] = None) -> moderngl.Texture3D:
    """The volume texture from :func:`area_sums`: the pyramid, then from the top level down
    each level's sources scattered to its receivers and composed over the coarser result;
    the last composition writes the texture (the caller's). The rest is in ``working``
    (default: made and freed here)."""
    gl = ctx.gl
    shapes = level_shapes(grid.shape)
    top = len(shapes) - 1
    cell = np.asarray(grid.cell_size, dtype=np.float64)
    face0 = cell_faces(cell)
    local = working is None
    if local:
        working = Working(ctx, grid, keep=False)
    texture = None
    try:
        levels, lists = pyramid(ctx, grid, sums, working)
        args = working.buffer("args", 16)
        tables = {}
        # Where levels 0 and 1 reach, per block (bits 1 and 2), when neither is the top level
        # (which reaches every receiver): the last composition skips their sums elsewhere.
        reach_res = tuple(-(-n // REACH_BLOCK) for n in grid.resolution)
        masked = top >= 2
        reach = working.buffer("reach", 4 * int(np.prod(reach_res)))
        reach.clear()
        block = {"SA_REACH_BLOCK": REACH_BLOCK}

        def scatter(lvl: int) -> moderngl.Buffer:
            """Level ``lvl``'s sources scattered to its receivers: their fixed-point sums."""
            ratio = 1 if lvl == 0 else 2
            rec_shape = shapes[lvl - 1] if lvl else shapes[0]
            kind = 2 if lvl == top else (0 if lvl == 0 else 1)
            part = working.buffer(f"part {lvl}", PART_BYTES * int(np.prod(rec_shape)))
            part.clear()
            shader = ctx.compute("bake/solid_angle_scatter.comp",
                                 {"SA_KIND": kind, "SA_FIXED_SOURCES": int(lvl == 0), **block})
            if kind == 2:  # the top level: an offset table to every receiver, in chunks
                offsets, n_offsets = offsets_for(lvl, ratio)
                z_groups = -(-n_offsets // SCATTER_CHUNK)
                shader["u_offsets"].value = n_offsets
                shader["u_chunk"].value = SCATTER_CHUNK
                offsets.bind_to_storage_buffer(1)
            else:  # the ball of receivers within reach of each source, a z slice each
                span = ratio * FAR + SPAN_MARGIN
                z_groups = int(np.floor(2 * span)) + 1
                shader["u_span"].value = span
                shader["u_reach_bit"].value = (1 << lvl) if masked and lvl <= 1 else 0
                shader["u_reach_res"].value = reach_res
                reach.bind_to_storage_buffer(5)
            indirect_args(ctx, lists[lvl], 3, args, z_groups)
            shader["u_src_res"].value = _res(shapes[lvl])
            shader["u_rec_res"].value = _res(rec_shape)
            shader["u_ratio"].value = ratio
            shader["u_cell"].value = tuple(float(c) for c in cell * 2 ** lvl)
            shader["u_face0"].value = tuple(float(f) for f in face0)
            shader["u_near"].value = NEAR
            shader["u_far"].value = FAR
            shader["u_reg"].value = REG
            shader["u_acc_scale"].value = ACC_SCALE
            if lvl:
                levels[lvl].bind_to_storage_buffer(0)
            else:
                shader["u_inv_fixed_scale"].value = 1.0 / FIXED_SCALE
                sums.bind_to_storage_buffer(4)
            part.bind_to_storage_buffer(2)
            lists[lvl].bind_to_storage_buffer(3)
            shader.run_indirect(args)
            return part

        def offsets_for(lvl: int, ratio: int) -> tuple[moderngl.Buffer, int]:
            if lvl not in tables:
                rows = top_offsets(shapes[lvl], ratio)
                padded = np.zeros((len(rows), 4), dtype=np.int32)
                padded[:, :3] = rows
                buf = working.buffer("top offsets", padded.nbytes)
                buf.write(padded.tobytes())
                tables[lvl] = (buf, len(rows))
            return tables[lvl]

        texture = gl.texture3d(grid.resolution, 4, dtype="f4")
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = texture.repeat_y = texture.repeat_z = False
        coarse = None
        coarse_shape = None
        # Levels top..2 leave their composed result on the next grid down; levels 1 and 0
        # (both on the volume's grid) are composed in one pass that writes the texture (a
        # one-level pyramid, top 0, composes level 0 alone).
        for lvl in range(top, 0 if top else -1, -1):
            final = lvl <= 1
            rec_shape = shapes[lvl - 1] if lvl else shapes[0]
            part = scatter(lvl)
            fine = scatter(0) if lvl == 1 else None
            gl.memory_barrier()
            use_reach = final and masked
            compose = ctx.compute("bake/solid_angle_compose.comp",
                                  {"SA_ACC": int(coarse is not None), "SA_LEVEL0": int(fine is not None),
                                   "SA_ENCODE": int(final), "SA_REACH": int(use_reach),
                                   "SA_SAMPLED": int(sampled_upsampling(ctx)), **block})
            compose["u_rec_res"].value = _res(rec_shape)
            if use_reach:
                compose["u_reach_res"].value = reach_res
                reach.bind_to_storage_buffer(5)
            compose["u_inv_acc_scale"].value = 1.0 / ACC_SCALE
            part.bind_to_storage_buffer(0)
            if fine is not None:
                fine.bind_to_storage_buffer(4)
            if coarse is not None:
                compose["u_acc_res"].value = _res(coarse_shape)
                compose["u_coarse"].value = list(range(len(coarse)))
                for unit, channel in enumerate(coarse):
                    channel.use(unit)
            if final:
                texture.bind_to_image(0, read=False, write=True)
            else:
                result = [working.field(f"field {lvl} {k}", rec_shape) for k in range(5)]
                for unit, channel in enumerate(result):
                    channel.bind_to_image(unit, read=False, write=True)
                compose["u_result"].value = list(range(5))
            compose.run(*_groups(rec_shape))
            gl.memory_barrier()
            if not final:
                coarse, coarse_shape = result, rec_shape
        return texture
    except BaseException:
        if texture is not None:
            texture.release()
        raise
    finally:
        if local:
            working.release()
