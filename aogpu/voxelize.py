"""Stage 2 (GPU): conservative voxelisation into per-cell, per-octant seeds.

Each triangle is projected along its dominant axis; every grid column its closed box
touches in that plane walks the cells its plane can reach and runs an exact closed
triangle/box test on each, writing with atomic max

* ``seeds[o, z, y, x]`` = max over the cell's triangles of ``max(0, n_hat . s_o) / sqrt(3)``
  (two-sided: ``|n_hat . s_o| / sqrt(3)``), and
* ``covered[z, y, x]`` = 1 where any triangle meets the cell.

Two ways to enumerate the (triangle, column) pairs, with identical results:

* ``"raster"``: a geometry shader emits each triangle's column quad and the rasteriser makes
  one fragment per column (``voxelize.vert/.geom/.frag``). Hardware rasterisers love this.
* ``"columns"``: a compute shader runs one invocation per pair, the pairs laid out by a
  prefix sum over triangles (``voxelize_columns.comp``). On CPU devices such as llvmpipe
  the per-primitive cost of the geometry stage dominates, and this is several times faster.

``aogpu.reference.voxelize`` is the float64 mirror of both.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from .errors import GridError
from .gl.context import Context, device_choice
from .gl.dispatch import groups_for
from .gl.octants import octant_layout, read_array
from .gl.scan import exclusive_scan
from .grid import VOXELIZE_METHODS, Grid, N_OCTANTS
from .mesh import Mesh


#: Farthest a vertex may lie from the grid, in cells: float32's integers are exact to 2^24.
MAX_GRID_COORDINATE = float(2**24)

#: Up to this many (triangle, column) pairs the columns voxeliser gets a per-pair triangle
#: index (4 bytes a pair, 64 MiB at most) instead of a binary search per invocation.
MAX_INDEXED_PAIRS = 2**24

#: Where the columns layout's triangle setup runs: ``"gpu"`` (compute passes; only the
#: grid-space vertices, the indices and the normals go up) or ``"host"`` (numpy). Both give
#: the same buffers, byte for byte.
SETUPS = ("gpu", "host")


@dataclass
class MeshUpload:
    """A mesh on the GPU in one grid's coordinates, laid out for one voxelisation method."""

    method: str
    n_faces: int
    buffers: dict[str, moderngl.Buffer]
    n_pairs: int = 0

    @property
    def nbytes(self) -> int:
        return sum(b.size for b in self.buffers.values())

    def release(self) -> None:
        for b in self.buffers.values():
            b.release()


@dataclass
class Coverage:
    """GPU buffers: ``seeds`` (8 * cells uint32 float bits, in the octant texture's texel
    order, :mod:`aogpu.gl.octants`) and ``covered`` (cells uint32)."""

    seeds: moderngl.Buffer
    covered: moderngl.Buffer

    def release(self) -> None:
        self.seeds.release()
        self.covered.release()


def face_normals(mesh: Mesh) -> np.ndarray:
    """Unit face normals (F, 3) float64, from the float64 mesh (right-handed winding)."""
    if mesh.normals is not None:
        return mesh.normals
    tri = mesh.triangles
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    # Scale each triangle's edges to order 1 first: the cross product of tiny edges would
    # underflow to 0 (a NaN normal) and of huge ones overflow.
    scale = np.maximum(np.abs(e1).max(axis=1), np.abs(e2).max(axis=1))[:, None]
    n = np.cross(e1 / scale, e2 / scale)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def grid_vertices(grid: Grid, mesh: Mesh) -> np.ndarray:
    """Vertices in grid coordinates as float32 (V, 3): what the GPU and reference both see.

    The subtraction happens in float64, so a mesh far from the origin keeps its precision.
    Raises :class:`GridError` when a vertex lies more than ``MAX_GRID_COORDINATE`` cells
    from the grid: float32 can no longer place it to within a cell.
    """
    # The mapping is affine per axis, so the farthest used vertex is a corner of the mesh's
    # box (cached on the Mesh): no pass over the faces here.
    far = float(np.abs(grid.to_grid(mesh.bounds)).max())
    if not far <= MAX_GRID_COORDINATE:
        raise GridError(
            f"a mesh vertex lies {far:.3g} cells from the grid, beyond the {MAX_GRID_COORDINATE:.0f} "
            "cells float32 can place to within one cell; give bounds that cover more of the mesh, "
            "or crop it"
        )
    return grid.to_grid(mesh.vertices).astype(np.float32)


def choose_method(ctx: Context, method: str | None = None) -> str:
    """``method``, else ``$AOGPU_VOXELIZE``, else ``"columns"`` on CPU devices, ``"raster"`` on GPUs."""
    return device_choice(ctx, method, "AOGPU_VOXELIZE", "columns", "raster", VOXELIZE_METHODS,
                         "voxelisation method")


def column_pairs(grid: Grid, tri: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle (F, 3, 3) in grid coordinates with mesh-space unit ``normals`` (F, 3):
    projection axis (F,), first column (F, 2) and column counts (F, 2), int64 -- the columns
    of the closed box in the projection plane, clipped to the grid."""
    # Everything runs on contiguous per-axis arrays: on (F, 3) slices, and with
    # take_along_axis, the same arithmetic costs several times more.
    cell = grid.cell_size
    an = [np.abs(np.ascontiguousarray(normals[:, k]) * cell[k]) for k in range(3)]
    # The grid-space normal is the mesh-space one scaled by the cell size; its largest
    # component picks the axis that makes the fewest cells per column (any axis is correct).
    axis = np.where((an[0] >= an[1]) & (an[0] >= an[2]), 0, np.where(an[1] >= an[2], 1, 2))
    corners = np.ascontiguousarray(tri.transpose(2, 1, 0))  # (axis, corner, F)
    corner_lo = np.minimum(np.minimum(corners[:, 0], corners[:, 1]), corners[:, 2])  # (3, F)
    corner_hi = np.maximum(np.maximum(corners[:, 0], corners[:, 1]), corners[:, 2])
    res = np.array(grid.resolution)
    lo = np.empty((len(axis), 2), dtype=np.int64)
    count = np.empty((len(axis), 2), dtype=np.int64)
    on_x, on_y = axis == 0, axis == 1
    for j, shift in enumerate((1, 2)):  # (u, v) = (axis + 1, axis + 2) mod 3, as projectToPlane in GLSL
        # Component (axis + shift) % 3 of each triangle (np.where: np.choose is ~5x slower).
        p0, p1, p2 = (shift % 3, (1 + shift) % 3, (2 + shift) % 3)
        first, last = touch_range(np.where(on_x, corner_lo[p0], np.where(on_y, corner_lo[p1], corner_lo[p2])),
                                  np.where(on_x, corner_hi[p0], np.where(on_y, corner_hi[p1], corner_hi[p2])))
        first = np.maximum(first, 0)
        lo[:, j] = first
        limit = np.where(on_x, res[p0], np.where(on_y, res[p1], res[p2]))
        count[:, j] = np.maximum(np.minimum(last + 1, limit) - first, 0)
    return axis, lo, count


#: The inclusive cell box that holds no cell.
EMPTY_BOX = np.array([[0, 0, 0], [-1, -1, -1]])


def touch_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive cell indices a closed box ``[lo, hi]`` (grid coordinates) touches, unclipped.

    The voxeliser's closed rule: cell ``k`` spans ``[k, k + 1]``, so it touches when
    ``ceil(lo) - 1 <= k <= floor(hi)``; a box ending exactly on a cell plane reaches both sides.
    """
    return np.ceil(lo).astype(np.int64) - 1, np.floor(hi).astype(np.int64)


def cell_box(grid: Grid, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """:func:`touch_range` clipped to the grid, as a (2, 3) box; :data:`EMPTY_BOX` if it misses."""
    first, last = touch_range(lo, hi)
    first = np.maximum(first, 0)
    last = np.minimum(last, np.array(grid.resolution) - 1)
    return np.stack([first, last]) if np.all(first <= last) else EMPTY_BOX.copy()


def occupied_box(grid: Grid, mesh: Mesh) -> np.ndarray:
    """Inclusive cell box (2, 3) int64, (x, y, z), that every cell a triangle can touch lies in.

    Uses the closed-touch rule of the voxeliser on the same float32 grid coordinates, so it
    is a superset of the covered cells. ``lo > hi`` on some axis when the mesh misses the grid.
    """
    # Rounding to float32 is monotone, so the grid coordinates of the box corners are the
    # extremes of the vertices' float32 grid coordinates.
    corners = grid.to_grid(mesh.bounds).astype(np.float32)
    return cell_box(grid, corners[0], corners[1])


def choose_setup(ctx: Context, setup: str | None = None) -> str:
    """``setup``, else ``$AOGPU_SETUP``, else ``"host"`` on CPU devices and ``"gpu"`` on GPUs.
    On llvmpipe the compute passes cost about 3x the numpy setup (bunny at 32^3: 48 against
    15 ms), because there the "GPU" is the same CPU, running gathers and a binary search per
    pair lane by lane."""
    return device_choice(ctx, setup, "AOGPU_SETUP", "host", "gpu", SETUPS, "triangle setup")


def upload(ctx: Context, grid: Grid, mesh: Mesh, method: str = "raster", setup: str | None = None) -> MeshUpload:
    """Put the mesh on the GPU for ``method``. The ``"columns"`` layout (per-triangle records,
    the prefix sum of their column pairs and a per-pair triangle index) is built where
    :func:`choose_setup` says: by compute passes (host work O(vertices) plus two casts of the
    face arrays) or in numpy (O(faces)); the buffers are the same."""
    ctx.make_current()
    gl = ctx.gl
    verts = grid_vertices(grid, mesh)
    if method == "raster":
        return MeshUpload(method, len(mesh.faces), {
            "vbo": gl.buffer(verts.tobytes()),
            "ibo": gl.buffer(mesh.faces.astype(np.uint32).tobytes()),
            "normals": gl.buffer(face_normals(mesh).astype(np.float32).tobytes()),
        })
    if choose_setup(ctx, setup) == "gpu" and _pairs_fit_uint32(grid, len(mesh.faces)):
        return _setup_on_gpu(ctx, grid, mesh, verts)
    return _setup_on_host(ctx, grid, mesh, verts)


def _pairs_fit_uint32(grid: Grid, n_faces: int) -> bool:
    # The GPU's prefix sum is uint32: safe when even every triangle at its largest possible
    # column count would fit; beyond that the host setup counts in int64 and refuses cleanly.
    a, b = sorted(grid.resolution)[1:]
    return n_faces * a * b < 2**32


def _setup_on_host(ctx: Context, grid: Grid, mesh: Mesh, verts: np.ndarray) -> MeshUpload:
    gl = ctx.gl
    normals64 = face_normals(mesh)
    tri = np.take(verts, mesh.faces, axis=0)  # fancy indexing with a 2D index is ~10x slower
    axis, first, count = column_pairs(grid, tri, normals64)
    per_tri = count[:, 0] * count[:, 1]
    start = np.zeros(len(tri) + 1, dtype=np.int64)
    np.cumsum(per_tri, out=start[1:])
    if start[-1] >= 2 ** 32:
        raise GridError(f"{start[-1]} triangle/column pairs exceed 2^32; lower the resolution")
    packed = np.empty((len(tri), 4, 4), dtype=np.float32)
    packed[:, :3, :3] = tri
    packed[:, 3, :3] = normals64
    packed[:, 0, 3] = axis
    packed[:, 1, 3] = first[:, 0]
    packed[:, 2, 3] = first[:, 1]
    packed[:, 3, 3] = count[:, 0]
    buffers = {
        "triangles": gl.buffer(packed.tobytes()),
        "pair_start": gl.buffer(start.astype(np.uint32).tobytes()),
    }
    if 0 < start[-1] <= MAX_INDEXED_PAIRS:
        buffers["pair_triangle"] = gl.buffer(np.repeat(np.arange(len(tri), dtype=np.uint32), per_tri).tobytes())
    return MeshUpload("columns", len(mesh.faces), buffers, n_pairs=int(start[-1]))


def _setup_on_gpu(ctx: Context, grid: Grid, mesh: Mesh, verts: np.ndarray) -> MeshUpload:
    gl = ctx.gl
    n_faces = len(mesh.faces)
    inputs = [gl.buffer(verts.tobytes()), gl.buffer(mesh.faces.astype(np.uint32).tobytes()),
              gl.buffer(face_normals(mesh).astype(np.float32).tobytes())]
    buffers = {"triangles": gl.buffer(reserve=64 * n_faces), "pair_start": gl.buffer(reserve=4 * (n_faces + 1))}
    try:
        # 1. Per triangle: its record and its number of column pairs (one more slot, 0).
        shader = ctx.compute("bake/setup_triangles.comp")
        shader["u_res"].value = grid.resolution
        shader["u_faces"].value = n_faces
        shader["u_cell"].value = tuple(float(c) for c in grid.cell_size)
        for binding, buf in enumerate(inputs + [buffers["triangles"], buffers["pair_start"]]):
            buf.bind_to_storage_buffer(binding)
        shader.run(*groups_for(n_faces + 1))
        gl.memory_barrier()
        # 2. The counts' exclusive prefix sum: pair_start, whose last entry is the total.
        exclusive_scan(ctx, buffers["pair_start"], n_faces + 1)
        n_pairs = int(np.frombuffer(buffers["pair_start"].read(4, offset=4 * n_faces), dtype=np.uint32)[0])
        # 3. The per-pair triangle index.
        if 0 < n_pairs <= MAX_INDEXED_PAIRS:
            buffers["pair_triangle"] = gl.buffer(reserve=4 * n_pairs)
            shader = ctx.compute("bake/setup_pair_index.comp")
            shader["u_pairs"].value = n_pairs
            shader["u_triangles"].value = n_faces
            buffers["pair_start"].bind_to_storage_buffer(3)
            buffers["pair_triangle"].bind_to_storage_buffer(4)
            shader.run(*groups_for(n_pairs))
            gl.memory_barrier()
    except BaseException:
        for buf in buffers.values():
            buf.release()
        raise
    finally:
        for buf in inputs:
            buf.release()
    return MeshUpload("columns", n_faces, buffers, n_pairs=n_pairs)


def pair_list(ctx: Context, mesh_gpu: MeshUpload) -> moderngl.Buffer:
    """An empty list of ``(pair, triangle)`` entries for a ``"columns"`` upload, laid out as
    ``shaders/bake/pair_list.glsl`` reads it: a uint count (padded to 16 bytes), then room
    for every pair."""
    listed = ctx.gl.buffer(reserve=16 + 8 * mesh_gpu.n_pairs)
    listed.write(np.zeros(4, dtype=np.uint32).tobytes())
    return listed


def voxelize(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False,
             into: Coverage | None = None) -> Coverage:
    """Rasterise the uploaded mesh, by the upload's method, into fresh coverage buffers or,
    with ``into``, on top of existing ones (atomic max: what is there stays unless exceeded)."""
    ctx.make_current()
    gl = ctx.gl
    if into is None:
        into = Coverage(seeds=gl.buffer(reserve=4 * N_OCTANTS * grid.n_cells),
                        covered=gl.buffer(reserve=4 * grid.n_cells))
        into.seeds.clear()
        into.covered.clear()
    seeds, covered = into.seeds, into.covered
    seeds.bind_to_storage_buffer(0)
    covered.bind_to_storage_buffer(1)
    defines = {"AO_TWO_SIDED": int(bool(two_sided))}
    if mesh_gpu.method == "raster":
        _voxelize_raster(ctx, grid, mesh_gpu, defines)
    else:
        _voxelize_columns(ctx, grid, mesh_gpu, defines)
    gl.memory_barrier()
    return into


def _voxelize_raster(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, defines: dict) -> None:
    gl = ctx.gl
    program = ctx.program("bake/voxelize.vert", "bake/voxelize.frag", "bake/voxelize.geom", defines=defines)
    side = max(grid.resolution)
    program["u_res"].value = grid.resolution
    program["u_octant_step"].value = octant_layout(grid.resolution).step
    program["u_plane_size"].value = float(side)
    mesh_gpu.buffers["normals"].bind_to_storage_buffer(2)
    vao = gl.vertex_array(program, [(mesh_gpu.buffers["vbo"], "3f", "in_grid")],
                          index_buffer=mesh_gpu.buffers["ibo"], index_element_size=4)
    # moderngl binds the last-bound framebuffer again after making this one: if someone
    # released that one while bound (a user's, on a shared context), start from the default.
    ctx.unbind_framebuffer()
    fbo = gl.empty_framebuffer((side, side))
    try:
        fbo.use()
        gl.viewport = (0, 0, side, side)
        gl.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3 * mesh_gpu.n_faces)
    finally:
        ctx.unbind_framebuffer()
        vao.release()
        fbo.release()


def _voxelize_columns(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, defines: dict) -> None:
    if mesh_gpu.n_pairs == 0:
        return
    indexed = "pair_triangle" in mesh_gpu.buffers
    shader = ctx.compute("bake/voxelize_columns.comp", {**defines, "AO_PAIR_TRIANGLE": int(indexed)})
    shader["u_res"].value = grid.resolution
    shader["u_octant_step"].value = octant_layout(grid.resolution).step
    shader["u_pairs"].value = mesh_gpu.n_pairs
    mesh_gpu.buffers["triangles"].bind_to_storage_buffer(2)
    mesh_gpu.buffers["pair_start"].bind_to_storage_buffer(3)
    if indexed:
        mesh_gpu.buffers["pair_triangle"].bind_to_storage_buffer(4)
    else:
        shader["u_triangles"].value = mesh_gpu.n_faces
    shader.run(*groups_for(mesh_gpu.n_pairs))


def clear_box(ctx: Context, grid: Grid, coverage: Coverage, box: np.ndarray) -> None:
    """Zero seeds and coverage in the inclusive cell box (2, 3), (x, y, z)."""
    ctx.make_current()
    extent = box[1] - box[0] + 1
    if np.any(extent <= 0):
        return
    shader = ctx.compute("bake/clear_box.comp")
    shader["u_res"].value = grid.resolution
    shader["u_box_lo"].value = tuple(int(v) for v in box[0])
    shader["u_box_hi"].value = tuple(int(v) for v in box[1])
    shader["u_octant_step"].value = octant_layout(grid.resolution).step
    coverage.seeds.bind_to_storage_buffer(0)
    coverage.covered.bind_to_storage_buffer(1)
    shader.run(*(int(e + 3) // 4 for e in extent))
    ctx.gl.memory_barrier()


def read_seeds(grid: Grid, coverage: Coverage) -> np.ndarray:
    """Seeds as (8, nz, ny, nx) float32."""
    return octant_layout(grid.resolution).octants(read_array(coverage.seeds, (N_OCTANTS * grid.n_cells,)))


def read_covered(grid: Grid, coverage: Coverage) -> np.ndarray:
    """Coverage as (nz, ny, nx) bool."""
    return read_array(coverage.covered, grid.shape, np.uint32) != 0
