"""Stage (GPU): a distance field on the bake's grid, from the same voxelisation.

Passes (``shaders/bake/distance_*.comp``; numpy mirror :mod:`aogpu.reference.distance`):

1. **seed**: every occupied cell (the voxeliser's coverage) records the triangle nearest its
   centre among those meeting it (two atomic passes over the voxeliser's column pairs);
2. **propagate**: Danielsson's vector propagation over the 8 octant sweeps, in the occlusion
   sweep's wavefront layouts (``"rows"`` or ``"planes"``, identical results): each cell keeps
   the nearest occupied cell among itself and its 3 upstream neighbours' choices (the rows
   layout holds the x neighbour's in a register), skipping, as the sweep does, the cells whose
   upstream cone misses the occupied box (they keep -1). It reads the coverage, and the resolve the
   seed triangles, from images that ``distance_occupancy.comp`` copies them to, and the refine
   the resolve's triangles from an image: on llvmpipe a storage-buffer load loops over the
   SIMD lanes (teapot 64³: the passes 1.4x faster than with the buffers);
3. **resolve**: per cell the nearest of the octants' cells (the occupancy's distance
   transform) and, of their seed triangles, the nearest to the cell centre;
4. **refine**: each cell also tries its 6 face neighbours' triangles, and stores the exact
   distance to the best one, in mesh units;
5. **sign** (closed meshes): winding numbers along grid rows, negative inside.

Distances are Euclidean in mesh units for any cell shape: the passes work in units of the
smallest cell edge (``metric`` coordinates) and scale at the end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import moderngl
import numpy as np

from .errors import GridError
from .gl.context import Context
from .gl.dispatch import cell_groups, groups_for, indirect_args
from .gl.octants import clear_texture, octant_layout, octant_texture, read_array, read_octants
from .grid import Grid, N_OCTANTS
from .mesh import Mesh
from .sweep import _local_size, diagonal_chunks
from .voxelize import MeshUpload, grid_vertices, pair_list

_NO_TRIANGLE = 0xFFFFFFFF


def metric_weights(grid: Grid) -> np.ndarray:
    """Per-axis weights (3,) float32 of the squared cell offsets: ``(h / min(h))**2``."""
    h = np.asarray(grid.cell_size, dtype=np.float64)
    return ((h / h.min()) ** 2).astype(np.float32)


def metric_vertices(grid: Grid, grid_vertices: np.ndarray) -> np.ndarray:
    """Grid coordinates (V, 3) scaled to units of the smallest cell edge (float32, as uploaded)."""
    h = np.asarray(grid.cell_size, dtype=np.float64)
    return (np.asarray(grid_vertices, dtype=np.float64) * (h / h.min())).astype(np.float32)


#: Largest grid the packed cell words of the propagation hold: 11 bits for x and y, 10 for z.
MAX_DISTANCE_RESOLUTION = (2048, 2048, 1024)
#: The field is float32 in mesh units (``AOVolume.distance``): a grid whose smallest cell edge
#: is below the first, or whose diagonal is above the second, would store distances that
#: underflow (a 1e-300 mesh: all 0) or overflow (1e140: all inf). Between them a float32 keeps
#: a thousandth of a cell with room to spare.
DISTANCE_UNIT_RANGE = (1e-30, 1e30)


def check_distance_scale(grid: Grid) -> None:
    """Refuse a distance field that float32 mesh units cannot hold (:data:`DISTANCE_UNIT_RANGE`)."""
    lo, hi = DISTANCE_UNIT_RANGE
    cell = float(np.min(grid.cell_size))
    extent = np.abs(np.asarray(grid.bounds[1], dtype=np.float64) - grid.bounds[0])
    diagonal = float(extent.max() * np.sqrt(3.0))  # a bound, without squares that under- or overflow
    if not (cell >= lo and diagonal <= hi):
        raise GridError(
            f"a distance field is stored as float32 in mesh units, which cannot hold this grid's "
            f"(smallest cell {cell:.3g}, diagonal up to {diagonal:.3g}; the range is {lo:g} to {hi:g}); "
            "scale the mesh into that range, or bake without distance=True"
        )


def unpack_cells(packed: np.ndarray, grid: Grid) -> np.ndarray:
    """Packed cell words ``x | y << 11 | z << 22`` (-1: none) to flat indices (-1: none), int64."""
    v = np.asarray(packed).astype(np.int64)
    nx, ny, _ = grid.resolution
    flat = ((v >> 22) & 0x3FF) * ny * nx + ((v >> 11) & 0x7FF) * nx + (v & 0x7FF)
    return np.where(v < 0, -1, flat)


def is_closed(mesh: Mesh) -> bool:
    """True when every edge is shared by exactly two faces that traverse it in opposite
    directions: a watertight, consistently wound mesh, whose inside is well defined. Where
    the faces' own vertex indices say otherwise, corners at the same position count as one
    vertex, so a surface whose vertices are split where it has two texture coordinates or
    normals (as trimesh loads such OBJ files) is as closed as the same surface with its
    vertices shared. (Indices first: closed shells that touch are closed by their indices,
    and welded they share edges four ways.)"""
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        return False
    if _edges_pair_up(f):
        return True
    # Positions compared as their 24 bytes, 3x faster than np.unique(axis=0); adding 0.0 turns
    # -0.0 into 0.0, the one pair of equal floats with other bytes (the values are finite).
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64) + 0.0
    _, welded = np.unique(v.view(np.dtype((np.void, 24))).ravel(), return_inverse=True)
    return _edges_pair_up(welded.reshape(-1)[f])


def _edges_pair_up(f: np.ndarray) -> bool:
    """Whether every directed edge of faces ``f`` (F, 3) appears once, and its reverse too."""
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(f.max()) + 1
    keys = np.sort(directed[:, 0] * n + directed[:, 1])
    if np.any(keys[1:] == keys[:-1]):  # an edge traversed twice the same way
        return False
    reverse = directed[:, 1] * n + directed[:, 0]
    at = np.minimum(np.searchsorted(keys, reverse), len(keys) - 1)
    return bool(np.all(keys[at] == reverse))  # every edge also traversed the other way


#: Triangles a row of the metric-triangle texture (3 RGBA32F texels each; distance_common.glsl).
METRIC_TRIANGLES_PER_ROW = 2048


@dataclass
class DistanceUpload:
    """The mesh laid out for the distance passes: metric triangles (a texture, 3 texels a
    triangle, :data:`METRIC_TRIANGLES_PER_ROW` a row) and the winding rows."""

    buffers: dict[str, moderngl.Buffer | moderngl.Texture]
    n_faces: int
    n_row_pairs: int

    def release(self) -> None:
        for b in self.buffers.values():
            b.release()


@dataclass
class DistanceResult:
    """GPU buffers of one distance bake (read them with :func:`read_distance`); ``nearest``,
    the propagation's 8 nearest cells a cell, is an octant texture (:mod:`aogpu.gl.octants`)."""

    buffers: dict[str, moderngl.Buffer | moderngl.Texture3D]
    signed: bool

    def release(self) -> None:
        for b in self.buffers.values():
            b.release()


def row_pairs(grid: Grid, verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle the grid rows ``(j, k)`` whose centre line its (y, z) box can hold: first
    row (F, 2) and row counts (F, 2), int64, from float32 grid vertices (V, 3)."""
    tri = verts.astype(np.float64)[faces]
    ny, nz = grid.resolution[1], grid.resolution[2]
    lo = np.maximum(np.ceil(tri[:, :, 1:].min(axis=1) - 0.5).astype(np.int64), 0)
    hi = np.minimum(np.floor(tri[:, :, 1:].max(axis=1) - 0.5).astype(np.int64), [ny - 1, nz - 1])
    return lo, np.maximum(hi - lo + 1, 0)


def upload_distance(ctx: Context, grid: Grid, mesh: Mesh, signed: bool) -> DistanceUpload:
    """Upload what the distance passes need beyond the voxeliser's column pairs (O(faces) numpy)."""
    gl = ctx.gl
    verts = grid_vertices(grid, mesh)
    rows = max(1, -(-len(mesh.faces) // METRIC_TRIANGLES_PER_ROW))
    if rows > int(gl.info["GL_MAX_TEXTURE_SIZE"]):
        raise GridError(
            f"a distance field of {len(mesh.faces)} triangles needs a texture of {rows} rows of "
            f"{METRIC_TRIANGLES_PER_ROW} triangles, above this device's GL_MAX_TEXTURE_SIZE "
            f"({gl.info['GL_MAX_TEXTURE_SIZE']}); simplify the mesh or bake without distance=True"
        )
    metric = np.zeros((rows * METRIC_TRIANGLES_PER_ROW, 3, 4), dtype=np.float32)
    metric[:len(mesh.faces), :, :3] = metric_vertices(grid, verts)[mesh.faces]
    buffers = {"metric": gl.texture((3 * METRIC_TRIANGLES_PER_ROW, rows), 4, metric.tobytes(), dtype="f4")}
    n_pairs = 0
    if signed:
        first, count = row_pairs(grid, verts, mesh.faces)
        per_tri = count[:, 0] * count[:, 1]
        start = np.zeros(len(per_tri) + 1, dtype=np.int64)
        np.cumsum(per_tri, out=start[1:])
        wind = np.zeros((len(mesh.faces), 3, 4), dtype=np.float32)
        wind[:, :, :3] = verts[mesh.faces]
        wind[:, 0, 3] = first[:, 0]
        wind[:, 1, 3] = first[:, 1]
        wind[:, 2, 3] = count[:, 0]
        buffers["winding_tris"] = gl.buffer(wind.tobytes())
        buffers["row_pair_start"] = gl.buffer(start.astype(np.uint32).tobytes())
        n_pairs = int(start[-1])
    return DistanceUpload(buffers, len(mesh.faces), n_pairs)


def _set_metric(shader: moderngl.ComputeShader, grid: Grid) -> None:
    h = np.asarray(grid.cell_size, dtype=np.float64)
    if "u_metric" in shader:
        shader["u_metric"].value = tuple(float(v) for v in (h / h.min()).astype(np.float32))
    if "u_metric_weights" in shader:
        shader["u_metric_weights"].value = tuple(float(v) for v in metric_weights(grid))


def distance(ctx: Context, grid: Grid, columns: MeshUpload, covered: moderngl.Buffer, upload: DistanceUpload,
             method: str = "rows", box: Optional[np.ndarray] = None) -> DistanceResult:
    """Run the distance passes; ``columns`` is the voxeliser's ``"columns"`` upload of the same
    mesh and ``covered`` its coverage (cells uint32). ``method`` is the propagation layout,
    ``"rows"`` or ``"planes"`` (``aogpu.sweep.choose_method``). ``box`` (2, 3), a cell box
    holding every covered cell (:func:`aogpu.voxelize.occupied_box`; default the whole grid),
    lets the propagation skip the cells with none upstream. Returns GPU buffers."""
    gl = ctx.gl
    n = grid.n_cells
    nx, ny, nz = grid.resolution
    buf: dict[str, moderngl.Buffer | moderngl.Texture3D] = {}
    try:
        buf["seed_distance"] = gl.buffer(np.full(n, 0x7F800000, dtype=np.uint32).tobytes())  # +inf
        buf["seed_triangle"] = gl.buffer(np.full(n, _NO_TRIANGLE, dtype=np.uint32).tobytes())
        # -1 (none) where the propagation skips a cell with no occupied cell upstream
        buf["nearest"] = octant_texture(ctx, grid.resolution, "i4", clear=False)
        clear_texture(ctx, buf["nearest"], -1)  # packCell's none
        buf["nearest_cell"] = gl.buffer(reserve=4 * n)
        buf["winding"] = gl.buffer(reserve=4 * n)
        buf["distance"] = gl.buffer(reserve=4 * n)
        buf["refined_triangle"] = gl.buffer(reserve=4 * n)
        signed = "winding_tris" in upload.buffers
        upload.buffers["metric"].use(0)  # distance_common.glsl's u_metric_triangles
        buf["seed_distance"].bind_to_storage_buffer(4)
        buf["seed_triangle"].bind_to_storage_buffer(5)

        # 1. seed triangles, over the voxeliser's (triangle, column) pairs: per triangle, and
        #    over the listed pairs of those that cross a cell face
        if columns.n_pairs:
            buf["walk"] = pair_list(ctx, columns)
            buf["walk_args"] = gl.buffer(reserve=16)
            columns.buffers["triangles"].bind_to_storage_buffer(2)
            columns.buffers["pair_start"].bind_to_storage_buffer(3)
            buf["walk"].bind_to_storage_buffer(7)  # indirect_args binds it there too, and its args at 6
            for seed_pass in (0, 1):
                for walk in (0, 1):
                    shader = ctx.compute("bake/distance_seed.comp",
                                         {"DISTANCE_SEED_PASS": seed_pass, "DISTANCE_SEED_WALK": walk})
                    shader["u_res"].value = grid.resolution
                    _set_metric(shader, grid)
                    if walk and seed_pass == 0:
                        indirect_args(ctx, buf["walk"], 7, buf["walk_args"])
                    if walk:
                        shader.run_indirect(buf["walk_args"])
                    else:
                        shader["u_triangles"].value = columns.n_faces
                        shader.run(*groups_for(columns.n_faces))
                    gl.memory_barrier()
            for name in ("walk", "walk_args"):  # needed by the seeds only
                buf.pop(name).release()

        # the coverage and the seed triangles as images, for the passes that read them per
        # octant (distance_occupancy.comp)
        buf["occupied"] = gl.texture3d(grid.resolution, 1, dtype="u1")
        buf["seed_triangles"] = gl.texture3d(grid.resolution, 1, dtype="u4")
        covered.bind_to_storage_buffer(0)
        buf["occupied"].bind_to_image(2, read=False, write=True)
        buf["seed_triangles"].bind_to_image(3, read=False, write=True)
        shader = ctx.compute("bake/distance_occupancy.comp")
        shader["u_res"].value = grid.resolution
        shader.run(*cell_groups((nx, ny, nz)))
        gl.memory_barrier()
        buf["occupied"].bind_to_image(2, read=True, write=False)
        buf["seed_triangles"].bind_to_image(3, read=True, write=False)

        # 2. propagation over the 8 octant sweeps
        buf["nearest"].bind_to_image(1, read=True, write=True)
        if method == "rows":
            local = _local_size(grid)
            shader = ctx.compute("bake/distance_sweep_rows.comp", {"SWEEP_LOCAL_SIZE": local})
        else:
            shader = ctx.compute("bake/distance_sweep_planes.comp")
        shader["u_res"].value = grid.resolution
        shader["u_octant_step"].value = octant_layout(grid.resolution).step
        if box is None:
            box = np.array([[0, 0, 0], [nx - 1, ny - 1, nz - 1]])
        shader["u_occupied_lo"].value = tuple(int(v) for v in box[0])
        shader["u_occupied_hi"].value = tuple(int(v) for v in box[1])
        _set_metric(shader, grid)
        if method == "rows":
            for d0, d1 in diagonal_chunks(grid, local):  # the sweep's loop budget holds
                shader["u_diagonals"].value = (d0, d1)
                shader.run(N_OCTANTS, 1, 1)
                gl.memory_barrier()
        else:
            for k in range(nx + ny + nz - 2):
                shader["u_plane"].value = k
                shader.run((nx + 7) // 8, (ny + 7) // 8, N_OCTANTS)
                gl.memory_barrier(gl.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        gl.memory_barrier()

        # 3. resolve: nearest occupied cell, first triangle estimate
        groups = cell_groups((nx, ny, nz))
        buf["best_triangle"] = gl.texture3d(grid.resolution, 1, dtype="u4")  # an image: refine reads 7 a cell
        buf["nearest_cell"].bind_to_storage_buffer(6)
        buf["best_triangle"].bind_to_image(4, read=False, write=True)
        shader = ctx.compute("bake/distance_resolve.comp")
        shader["u_res"].value = grid.resolution
        shader["u_octant_step"].value = octant_layout(grid.resolution).step
        buf["nearest"].bind_to_image(1, read=True, write=False)
        _set_metric(shader, grid)
        shader.run(*groups)
        gl.memory_barrier()
        for name in ("occupied", "seed_triangles"):  # read up to the resolve only
            buf.pop(name).release()

        # 5. sign: winding numbers along rows (before refine, which applies it)
        buf["winding"].bind_to_storage_buffer(9)
        if signed:
            buf["row_counts"] = gl.buffer(reserve=4 * ny * nz * (nx + 1))
            buf["row_counts"].clear()
            buf["row_counts"].bind_to_storage_buffer(14)
            if upload.n_row_pairs:
                upload.buffers["winding_tris"].bind_to_storage_buffer(12)
                upload.buffers["row_pair_start"].bind_to_storage_buffer(13)
                shader = ctx.compute("bake/distance_winding.comp")
                shader["u_res"].value = grid.resolution
                shader["u_pairs"].value = upload.n_row_pairs
                shader["u_triangles"].value = upload.n_faces
                shader.run(*groups_for(upload.n_row_pairs))
                gl.memory_barrier()
            shader = ctx.compute("bake/distance_winding_sum.comp")
            shader["u_res"].value = grid.resolution
            shader.run((ny * nz + 63) // 64, 1, 1)
            gl.memory_barrier()
        else:
            buf["winding"].clear()

        # 4. refine: the face neighbours' triangles, exact distance, mesh units, sign
        buf["best_triangle"].bind_to_image(4, read=True, write=False)
        buf["distance"].bind_to_storage_buffer(10)
        buf["refined_triangle"].bind_to_storage_buffer(11)
        shader = ctx.compute("bake/distance_refine.comp")
        shader["u_res"].value = grid.resolution
        shader["u_unit"].value = float(np.min(grid.cell_size))
        shader["u_signed"].value = int(signed)
        _set_metric(shader, grid)
        shader.run(*groups)
        gl.memory_barrier()
    except BaseException:
        for b in buf.values():
            b.release()
        raise
    return DistanceResult(buf, signed)


def read_distance(grid: Grid, result: DistanceResult, everything: bool = False) -> dict[str, np.ndarray]:
    """The field (nz, ny, nx) float32 in mesh units as ``{"distance": ...}``; with
    ``everything`` also the intermediate buffers (``nearest`` (8, nz, ny, nx) int32, ...)."""
    def read(name: str, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
        return read_array(result.buffers[name], shape, dtype)

    out = {"distance": read("distance", np.float32, grid.shape)}
    if everything:
        out["nearest"] = unpack_cells(read_octants(result.buffers["nearest"], grid.resolution, np.int32), grid)
        out["nearest_cell"] = unpack_cells(read("nearest_cell", np.int32, grid.shape), grid)
        out["seed_triangle"] = read("seed_triangle", np.uint32, grid.shape)
        out["seed_distance"] = read("seed_distance", np.float32, grid.shape)
        out["best_triangle"] = read("best_triangle", np.uint32, grid.shape)
        out["refined_triangle"] = read("refined_triangle", np.uint32, grid.shape)
        out["winding"] = read("winding", np.int32, grid.shape)
    return out
