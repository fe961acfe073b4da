"""Stage 2 (GPU): conservative voxelisation into per-cell, per-octant seeds.

A geometry shader projects each triangle along its dominant axis and emits the quad of the
grid columns its closed box touches; the fragment shader runs an exact closed
triangle/box test on the cells of each column and writes, with atomic max,

* ``seeds[o, z, y, x]`` = max over the cell's triangles of ``max(0, n_hat . s_o) / sqrt(3)``
  (two-sided: ``|n_hat . s_o| / sqrt(3)``), and
* ``covered[z, y, x]`` = 1 where any triangle meets the cell.

``aogpu.reference.voxelize`` is the float64 mirror.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from .errors import GridError
from .gl.context import Context
from .grid import Grid, N_OCTANTS

#: Farthest a vertex may lie from the grid, in cells: float32's integers are exact to 2^24.
MAX_GRID_COORDINATE = float(2**24)
from .mesh import Mesh


@dataclass
class MeshUpload:
    """A mesh on the GPU in one grid's coordinates."""

    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    normals: moderngl.Buffer
    n_faces: int

    def release(self) -> None:
        for b in (self.vbo, self.ibo, self.normals):
            b.release()


@dataclass
class Coverage:
    """GPU buffers: ``seeds`` (8 * cells uint32 float bits) and ``covered`` (cells uint32)."""

    seeds: moderngl.Buffer
    covered: moderngl.Buffer

    def release(self) -> None:
        self.seeds.release()
        self.covered.release()


def face_normals(mesh: Mesh) -> np.ndarray:
    """Unit face normals (F, 3) float64, from the float64 mesh (right-handed winding)."""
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
    g = grid.to_grid(mesh.vertices[np.unique(mesh.faces)])
    far = float(np.abs(g).max()) if g.size else 0.0
    if not far <= MAX_GRID_COORDINATE:
        raise GridError(
            f"a mesh vertex lies {far:.3g} cells from the grid, beyond the {MAX_GRID_COORDINATE:.0f} "
            "cells float32 can place to within one cell; give bounds that cover more of the mesh, "
            "or crop it"
        )
    return grid.to_grid(mesh.vertices).astype(np.float32)


def upload(ctx: Context, grid: Grid, mesh: Mesh) -> MeshUpload:
    gl = ctx.gl
    return MeshUpload(
        vbo=gl.buffer(grid_vertices(grid, mesh).tobytes()),
        ibo=gl.buffer(mesh.faces.astype(np.uint32).tobytes()),
        normals=gl.buffer(face_normals(mesh).astype(np.float32).tobytes()),
        n_faces=len(mesh.faces),
    )


def voxelize(ctx: Context, grid: Grid, mesh_gpu: MeshUpload, two_sided: bool = False) -> Coverage:
    """Rasterise the uploaded mesh into fresh coverage buffers."""
    gl = ctx.gl
    program = ctx.program("bake/voxelize.vert", "bake/voxelize.frag", "bake/voxelize.geom",
                          defines={"AO_TWO_SIDED": int(bool(two_sided))})
    nx, ny, nz = grid.resolution
    side = max(nx, ny, nz)
    program["u_res"].value = (nx, ny, nz)
    program["u_plane_size"].value = float(side)

    seeds = gl.buffer(reserve=4 * N_OCTANTS * grid.n_cells)
    covered = gl.buffer(reserve=4 * grid.n_cells)
    seeds.clear()
    covered.clear()
    seeds.bind_to_storage_buffer(0)
    covered.bind_to_storage_buffer(1)
    mesh_gpu.normals.bind_to_storage_buffer(2)

    vao = gl.vertex_array(program, [(mesh_gpu.vbo, "3f", "in_grid")], index_buffer=mesh_gpu.ibo,
                          index_element_size=4)
    fbo = gl.empty_framebuffer((side, side))
    try:
        fbo.use()
        gl.viewport = (0, 0, side, side)
        gl.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3 * mesh_gpu.n_faces)
        gl.memory_barrier()
    finally:
        ctx.unbind_framebuffer()
        vao.release()
        fbo.release()
    return Coverage(seeds=seeds, covered=covered)


def read_seeds(grid: Grid, coverage: Coverage) -> np.ndarray:
    """Seeds as (8, nz, ny, nx) float32."""
    return np.frombuffer(coverage.seeds.read(), dtype=np.float32).reshape((N_OCTANTS,) + grid.shape).copy()


def read_covered(grid: Grid, coverage: Coverage) -> np.ndarray:
    """Coverage as (nz, ny, nx) bool."""
    return np.frombuffer(coverage.covered.read(), dtype=np.uint32).reshape(grid.shape) != 0
