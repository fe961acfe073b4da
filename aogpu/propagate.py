"""Stage 3, alternative to the sweep (GPU): the solid-angle propagation of :mod:`aogpu.solid_angle`.

``propagation="solid-angle"`` in :func:`aogpu.bake`: the mesh's clipped area per cell
(``solid_angle_seeds.comp``), a pyramid of pooled sums that also lists each level's non-empty
cells (``solid_angle_pool.comp``) and, per level from the top down, the solid angle of each
listed cell's surface scattered to the receivers within reach (``solid_angle_scatter.comp``,
an indirect dispatch sized on the GPU, ``gl.dispatch.indirect_args``), composed over the coarser levels'
upsampled result (``solid_angle_compose.comp``); the last composition writes the texture.
With ``composition="visibility-finer"`` the distance zones are scattered nearest first, each
pair weighed by what the nearer zones' cap leaves visible (``solid_angle_cap.comp``), and the
receiver grids' sums add (:func:`_compose_visibility`); ``"visibility-finer-own"`` starts the
volume grid's sums with each cell's own surface, exactly, in the seeds pass (:class:`OwnCell`).
It replaces voxelise, sweep and encode; the numpy mirror is :mod:`aogpu.reference.propagate_tensor`
over :mod:`aogpu.reference.propagate` (bands), :mod:`aogpu.reference.propagate_visibility`
(visibility).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import moderngl
import numpy as np

from .gl.context import Context
from .gl.dispatch import cell_groups, groups_for, indirect_args
from .grid import PROPAGATIONS, Grid  # noqa: F401  (PROPAGATIONS re-exported)
from .errors import GridError
from .solid_angle import (ACC_SCALE, COMPOSITIONS, DEVICE_BYTES_PER_CELL, FAR, FIXED_SCALE, FULL_CAP_WEIGHT, NEAR,
                          OWN_CELL_COMPOSITIONS, PART_BYTES, REACH_BLOCK, REG, SCATTER_CHUNK, SEED_WORDS,
                          SPAN_MARGIN, VARIANCE_WEIGHT, VEC4_PER_CELL, VISIBILITY_ACC_SCALE, cell_faces, kernel_cells,
                          level_shapes, receiver_grid, top_offsets, zones)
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


@dataclass
class OwnCell:
    """The own cells' target (:data:`aogpu.solid_angle.OWN_CELL_COMPOSITIONS`): the volume
    grid's part buffer, which the seeds pass starts with each cell's own surface and
    :func:`_compose_visibility` goes on with, and the reach mask it marks (blocks along x, y, z
    in ``blocks``). Both are ``working``'s (:func:`own_cell_target`)."""

    part: moderngl.Buffer
    reach: moderngl.Buffer
    blocks: tuple[int, int, int]


def _reach_blocks(grid: Grid) -> tuple[int, int, int]:
    return tuple(-(-n // REACH_BLOCK) for n in grid.resolution)


def own_cell_target(grid: Grid, working: Working) -> OwnCell:
    """The cleared part buffer and reach mask of the volume's grid, under the roles
    :func:`_compose_visibility` uses, for :func:`area_sums` to add the own cells to."""
    blocks = _reach_blocks(grid)
    target = OwnCell(working.buffer("part 0", PART_BYTES * grid.n_cells),
                     working.buffer("reach", 4 * int(np.prod(blocks))), blocks)
    target.part.clear()
    target.reach.clear()
    return target


def area_sums(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False,
              working: Optional[Working] = None, own: Optional[OwnCell] = None) -> moderngl.Buffer:
    """Fixed-point sums of the clipped parts, (cells, SEED_WORDS) uint32, two's complement
    (the layout of :data:`aogpu.solid_angle.VEC4_PER_CELL`; ``solid_angle_seeds.comp``);
    ``mesh_gpu`` must be a ``"columns"`` upload. With ``own`` the same pass adds each cell's own
    surface to ``own.part`` (``solid_angle_own.glsl``). The buffer is the caller's to release,
    or with ``working`` that working memory's."""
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
            defines = {"AO_TWO_SIDED": int(bool(two_sided)), "SA_SEED_PASS": seed_pass}
            if own is not None:
                defines.update(SA_OWN=1, SA_REACH_BLOCK=REACH_BLOCK)
            shader = ctx.compute("bake/solid_angle_seeds.comp", defines)
            shader["u_res"].value = grid.resolution
            shader["u_fixed_scale"].value = FIXED_SCALE
            if own is not None:
                shader["u_kernel_cell"].value = tuple(float(c) for c in kernel_cells(grid.cell_size))
                shader["u_own_acc_scale"].value = VISIBILITY_ACC_SCALE
                shader["u_reach_res"].value = own.blocks
                own.part.bind_to_storage_buffer(5)  # each pass: indirect_args binds its args at 6
                own.reach.bind_to_storage_buffer(6)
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
    cell = kernel_cells(grid.cell_size)  # the scatter's unit, which the second moments use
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
        shader["u_fine_cell"].value = tuple(float(c) for c in cell * 2 ** max(i - 1, 0))
        shader["u_fine_res"].value = _res(shapes[i - 1] if i else shape)
        shader["u_coarse_res"].value = _res(shape)
        listed.bind_to_storage_buffer(3)
        shader.run(*_groups(shape))
        ctx.gl.memory_barrier()
    return levels, lists


def propagate(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False,
              composition: str = "bands") -> moderngl.Texture3D:
    """The volume texture (RGBA32F, LINEAR, CLAMP_TO_EDGE) of the uploaded (``"columns"``) mesh."""
    working = Working(ctx, grid)
    try:
        own = own_cell_target(grid, working) if composition in OWN_CELL_COMPOSITIONS else None
        sums = area_sums(ctx, grid, mesh_gpu, two_sided, working, own)
        return propagate_sums(ctx, grid, sums, working, composition, own)
    finally:
        working.release()


def _volume_texture(gl: moderngl.Context, grid: Grid) -> moderngl.Texture3D:
    """The bake's result texture (RGBA32F, LINEAR, CLAMP_TO_EDGE) on ``grid``, the caller's."""
    texture = gl.texture3d(grid.resolution, 4, dtype="f4")
    texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
    texture.repeat_x = texture.repeat_y = texture.repeat_z = False
    return texture


class _Scatter:
    """One bake's scatters (``solid_angle_scatter.comp``): a level's sources onto the receivers
    of a grid ``ratio`` times finer, into a part buffer of fixed-point sums."""

    def __init__(self, ctx: Context, grid: Grid, working: Working, sums: moderngl.Buffer,
                 levels: list, lists: list):
        self.ctx, self.working, self.sums, self.levels, self.lists = ctx, working, sums, levels, lists
        self.shapes = level_shapes(grid.shape)
        self.top = len(self.shapes) - 1
        self.cell = kernel_cells(grid.cell_size)
        self.face0 = cell_faces(self.cell)
        self.args = working.buffer("args", 16)
        self.tables: dict = {}

    def run(self, lvl: int, part: moderngl.Buffer, rec_shape: tuple, ratio: int, *, span_cells: float = FAR,
            defines: Optional[dict] = None, acc_scale: float = ACC_SCALE, reach: Optional[tuple] = None,
            uniforms: Optional[dict] = None, textures: Sequence[tuple[str, moderngl.Texture3D]] = ()) -> None:
        """Level ``lvl``'s sources into ``part``, receivers on a grid of shape ``rec_shape``.
        Below the top a source reaches the receivers within ``span_cells`` of its cells;
        ``reach`` is ``(buffer, bit, blocks)`` to record where, or None; ``uniforms`` and
        ``textures`` (name, texture) are the variant's own (``defines``)."""
        kind = 2 if lvl == self.top else (0 if lvl == 0 else 1)
        shader = self.ctx.compute("bake/solid_angle_scatter.comp",
                                  {"SA_KIND": kind, "SA_FIXED_SOURCES": int(lvl == 0),
                                   "SA_REACH_BLOCK": REACH_BLOCK, **(defines or {})})
        if kind == 2:  # the top level: an offset table to every receiver, in chunks
            offsets, n_offsets = self._offsets(lvl, ratio)
            z_groups = -(-n_offsets // SCATTER_CHUNK)
            shader["u_offsets"].value = n_offsets
            shader["u_chunk"].value = SCATTER_CHUNK
            offsets.bind_to_storage_buffer(1)
        else:  # the ball of receivers within reach of each source, a z slice each
            span = ratio * span_cells + SPAN_MARGIN
            z_groups = int(np.floor(2 * span)) + 1
            shader["u_span"].value = span
            buffer, bit, blocks = reach if reach is not None else (None, 0, (1, 1, 1))
            shader["u_reach_bit"].value = bit
            shader["u_reach_res"].value = blocks
            if buffer is not None:
                buffer.bind_to_storage_buffer(5)
        indirect_args(self.ctx, self.lists[lvl], 3, self.args, z_groups)
        shader["u_src_res"].value = _res(self.shapes[lvl])
        shader["u_rec_res"].value = _res(rec_shape)
        shader["u_ratio"].value = ratio
        shader["u_cell"].value = tuple(float(c) for c in self.cell * 2 ** lvl)
        shader["u_face0"].value = tuple(float(f) for f in self.face0)
        shader["u_near"].value = NEAR
        shader["u_far"].value = FAR
        shader["u_reg"].value = REG
        shader["u_acc_scale"].value = acc_scale
        for name, value in (uniforms or {}).items():
            if name in shader:  # level 0's sources have no variance to weigh
                shader[name].value = value
        for unit, (name, texture) in enumerate(textures):
            texture.use(unit)
            shader[name].value = unit
        if lvl:
            self.levels[lvl].bind_to_storage_buffer(0)
        else:
            shader["u_inv_fixed_scale"].value = 1.0 / FIXED_SCALE
            self.sums.bind_to_storage_buffer(4)
        part.bind_to_storage_buffer(2)
        self.lists[lvl].bind_to_storage_buffer(3)
        shader.run_indirect(self.args)

    def _offsets(self, lvl: int, ratio: int) -> tuple[moderngl.Buffer, int]:
        if (lvl, ratio) not in self.tables:
            rows = top_offsets(self.shapes[lvl], ratio)
            padded = np.zeros((len(rows), 4), dtype=np.int32)
            padded[:, :3] = rows
            buf = self.working.buffer(f"top offsets {ratio}", padded.nbytes)
            buf.write(padded.tobytes())
            self.tables[lvl, ratio] = (buf, len(rows))
        return self.tables[lvl, ratio]


def propagate_sums(ctx: Context, grid: Grid, sums: moderngl.Buffer,
                   working: Optional[Working] = None, composition: str = "bands",
                   own: Optional[OwnCell] = None) -> moderngl.Texture3D:
    """The volume texture from :func:`area_sums`: the pyramid, then each level's sources
    scattered to its receivers and composed (``composition``, one of
    :data:`aogpu.solid_angle.COMPOSITIONS`: :func:`_compose_bands` or
    :func:`_compose_visibility`); the last composition writes the texture (the caller's).
    ``own``, the own cells :func:`area_sums` added, is needed by (and only by) the
    :data:`aogpu.solid_angle.OWN_CELL_COMPOSITIONS`. The rest is in ``working`` (default: made
    and freed here)."""
    if composition not in COMPOSITIONS:
        raise GridError(f"unknown composition {composition!r}; choose one of {', '.join(COMPOSITIONS)}")
    if composition in OWN_CELL_COMPOSITIONS and own is None:
        raise ValueError(f"composition {composition!r} needs the own cells' sums: "
                         "area_sums(..., own=own_cell_target(grid, working))")
    if own is not None and composition not in OWN_CELL_COMPOSITIONS:
        raise ValueError(f"composition {composition!r} takes no own cells' sums; pass own=None")
    local = working is None
    if local:
        working = Working(ctx, grid, keep=False)
    texture = None
    try:
        levels, lists = pyramid(ctx, grid, sums, working)
        scatter = _Scatter(ctx, grid, working, sums, levels, lists)
        texture = _volume_texture(ctx.gl, grid)
        if composition == "bands":
            _compose_bands(ctx, grid, scatter, working, texture)
        else:
            _compose_visibility(ctx, grid, scatter, working, texture, own)
        return texture
    except BaseException:
        if texture is not None:
            texture.release()
        raise
    finally:
        if local:
            working.release()


def _compose(ctx: Context, rec_shape: tuple, part: moderngl.Buffer, coarse: Optional[tuple], *,
             inv_acc_scale: float, defines: dict, level0: Optional[moderngl.Buffer] = None,
             reach: Optional[tuple] = None, texture: Optional[moderngl.Texture3D] = None,
             result: Sequence[moderngl.Texture3D] = ()) -> None:
    """One ``solid_angle_compose.comp`` pass on a grid of shape ``rec_shape``: ``part``'s sums
    (and ``level0``'s) over ``coarse`` (its 5 fields and their shape, or None), into
    ``texture`` (encoded) or the 5 fields ``result``; ``reach`` is ``(buffer, blocks)``."""
    compose = ctx.compute("bake/solid_angle_compose.comp",
                          {"SA_ACC": int(coarse is not None), "SA_LEVEL0": int(level0 is not None),
                           "SA_ENCODE": int(texture is not None), "SA_REACH": int(reach is not None),
                           "SA_SAMPLED": int(sampled_upsampling(ctx)), "SA_REACH_BLOCK": REACH_BLOCK,
                           **defines})
    compose["u_rec_res"].value = _res(rec_shape)
    if reach is not None:
        compose["u_reach_res"].value = reach[1]
        reach[0].bind_to_storage_buffer(5)
    compose["u_inv_acc_scale"].value = inv_acc_scale
    part.bind_to_storage_buffer(0)
    if level0 is not None:
        level0.bind_to_storage_buffer(4)
    if coarse is not None:
        fields, coarse_shape = coarse
        compose["u_acc_res"].value = _res(coarse_shape)
        compose["u_coarse"].value = list(range(len(fields)))
        for unit, channel in enumerate(fields):
            channel.use(unit)
    if texture is not None:
        texture.bind_to_image(0, read=False, write=True)
    else:
        for unit, channel in enumerate(result):
            channel.bind_to_image(unit, read=False, write=True)
        compose["u_result"].value = list(range(len(result)))
    compose.run(*_groups(rec_shape))
    ctx.gl.memory_barrier()


def _compose_bands(ctx: Context, grid: Grid, scatter: _Scatter, working: Working,
                   texture: moderngl.Texture3D) -> None:
    """``composition="bands"``: from the top level down, each level's band at the cells of
    the level below (levels 1 and 0 both at the volume's) composed over the coarser result,
    upsampled (``solid_angle_compose.comp``; the reference's ``propagate``)."""
    gl = ctx.gl
    shapes, top = scatter.shapes, scatter.top
    # Where levels 0 and 1 reach, per block (bits 1 and 2), when neither is the top level
    # (which reaches every receiver): the last composition skips their sums elsewhere.
    reach_res = _reach_blocks(grid)
    masked = top >= 2
    reach = working.buffer("reach", 4 * int(np.prod(reach_res)))
    reach.clear()

    def level_part(lvl: int) -> moderngl.Buffer:
        """Level ``lvl``'s sources scattered to its receivers: their fixed-point sums."""
        rec_shape = shapes[lvl - 1] if lvl else shapes[0]
        part = working.buffer(f"part {lvl}", PART_BYTES * int(np.prod(rec_shape)))
        part.clear()
        bit = (1 << lvl) if masked and lvl <= 1 else 0
        scatter.run(lvl, part, rec_shape, 1 if lvl == 0 else 2, reach=(reach, bit, reach_res))
        return part

    coarse = None
    # Levels top..2 leave their composed result on the next grid down; levels 1 and 0
    # (both on the volume's grid) are composed in one pass that writes the texture (a
    # one-level pyramid, top 0, composes level 0 alone).
    for lvl in range(top, 0 if top else -1, -1):
        final = lvl <= 1
        rec_shape = shapes[lvl - 1] if lvl else shapes[0]
        part = level_part(lvl)
        fine = level_part(0) if lvl == 1 else None
        gl.memory_barrier()
        result = () if final else [working.field(f"field {lvl} {k}", rec_shape) for k in range(5)]
        _compose(ctx, rec_shape, part, coarse, inv_acc_scale=1.0 / ACC_SCALE, defines={}, level0=fine,
                 reach=(reach, reach_res) if final and masked else None, texture=texture if final else None,
                 result=result)
        if not final:
            coarse = (result, rec_shape)


#: ``composition="visibility-finer"``'s scatter fades (``u_fade``, solid_angle_scatter.comp).
_FADE_CODES = {"whole": 0, "inner": 1, "outer": 2}


def _compose_visibility(ctx: Context, grid: Grid, scatter: _Scatter, working: Working,
                        texture: moderngl.Texture3D, own: Optional[OwnCell] = None) -> None:
    """``composition="visibility-finer"``: the distance zones nearest first
    (:func:`aogpu.solid_angle.zones`), each level's sources on the cells of
    :func:`aogpu.solid_angle.receiver_grid`, every receiver grid's sums in one part buffer.
    Before each zone after the first, ``solid_angle_cap.comp`` takes the zones before it at
    the grids it reaches (a grid's own sums and the finer grid's total) and their cap, which the
    zone's scatters weigh each pair by. The grids' sums then add, from the coarsest down
    (``solid_angle_compose.comp`` with ``SA_SUM``). Mirrors
    :func:`aogpu.reference.propagate_visibility.propagate_visibility` with ``receivers="finer"``.
    With ``own`` the volume grid's sums and reach start from the own cells' (:func:`area_sums`):
    the nearest zone, which hides from the second zone on."""
    gl = ctx.gl
    shapes, top = scatter.shapes, scatter.top
    last = receiver_grid(top)
    # The volume grid's sums and the coarser grids' results are the bands' roles (the same
    # sizes): a context that bakes both compositions keeps one set of its largest buffers.
    # Without own cells the volume grid starts from the same roles, cleared (own_cell_target).
    start = own if own is not None else own_cell_target(grid, working)
    parts = [start.part]
    for g in range(1, last + 1):
        part = working.buffer(f"visibility part {g}", PART_BYTES * int(np.prod(shapes[g])))
        part.clear()
        parts.append(part)
    # The volume's grid has no total of its own (its sums are one); those above do.
    totals = [None] + [[working.field(f"visibility total {g} {k}", shapes[g]) for k in range(3)]
                       for g in range(1, last + 1)]
    caps = [working.field(f"visibility cap {g}", shapes[g]) for g in range(last + 1)]
    # Where the scatters onto the volume's grid reach (bit 1, as the compositions read it),
    # when none of them is the top level's (which reaches every receiver unrecorded): the
    # cap passes and the last composition read no sums elsewhere.
    reach, reach_res = start.reach, start.blocks
    masked = last >= 1

    def cap_pass(g: int) -> None:
        mode = min(g, 2)
        shader = ctx.compute("bake/solid_angle_cap.comp",
                             {"SA_FINER": mode, "SA_REACH": int(masked and g <= 1), "SA_REACH_BLOCK": REACH_BLOCK})
        shader["u_res"].value = _res(shapes[g])
        shader["u_inv_acc_scale"].value = 1.0 / VISIBILITY_ACC_SCALE
        shader["u_full_cap_weight"].value = FULL_CAP_WEIGHT
        parts[g].bind_to_storage_buffer(0)
        if masked and g <= 1:
            shader["u_reach_res"].value = reach_res
            reach.bind_to_storage_buffer(5)
        if g:
            shader["u_finer_res"].value = _res(shapes[g - 1])
            for unit, channel in enumerate(totals[g]):
                channel.bind_to_image(unit, read=False, write=True)
            shader["u_total"].value = [0, 1, 2]
        if g == 1:
            parts[0].bind_to_storage_buffer(1)
        elif g >= 2:
            shader["u_finer"].value = [0, 1, 2]
            for unit, channel in enumerate(totals[g - 1]):
                channel.use(unit)
        caps[g].bind_to_image(3, read=False, write=True)
        shader.run(*_groups(shapes[g]))
        gl.memory_barrier()

    stale = 1  # the finest grid above the volume's whose total the last scatters changed
    for index, zone in enumerate(zones(top)):
        grids = [receiver_grid(lvl) for lvl, _ in zone]
        if index:  # the nearest zone has nothing nearer
            for g in sorted(set(grids)):
                if g == 0:
                    cap_pass(0)
                else:  # each total above the volume's grid is made of the one below
                    for k in range(stale, g + 1):
                        cap_pass(k)
                    stale = max(stale, g + 1)
        for (lvl, fade), g in zip(zone, grids):
            uniforms = {"u_fade": _FADE_CODES[fade], "u_variance_weight": VARIANCE_WEIGHT, "u_hidden": bool(index)}
            bit = 2 if masked and g == 0 else 0
            scatter.run(lvl, parts[g], shapes[g], 2 ** (lvl - g), span_cells=NEAR if fade == "inner" else FAR,
                        defines={"SA_VISIBILITY": 1}, acc_scale=VISIBILITY_ACC_SCALE, uniforms=uniforms,
                        textures=[("u_cap", caps[g])], reach=(reach, bit, reach_res))
        gl.memory_barrier()
        stale = min(stale, max(min(grids), 1))
    coarse = None
    for g in range(last, -1, -1):
        result = () if g == 0 else [working.field(f"field {g + 1} {k}", shapes[g]) for k in range(5)]
        _compose(ctx, shapes[g], parts[g], coarse, inv_acc_scale=1.0 / VISIBILITY_ACC_SCALE,
                 defines={"SA_SUM": 1}, reach=(reach, reach_res) if g == 0 and masked else None,
                 texture=texture if g == 0 else None, result=result)
        coarse = (result, shapes[g])
