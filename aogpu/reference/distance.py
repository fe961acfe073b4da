"""Reference distance field: numpy mirror of ``aogpu.distance`` (``shaders/bake/distance_*``).

Five steps, each mirrored by one GPU pass:

1. **Seed triangles.** Every occupied cell (a cell the voxeliser's exact closed test says a
   triangle meets) records the triangle among those meeting it whose exact distance to the
   cell centre is smallest (ties: the lowest triangle index).
2. **Propagation** (Danielsson 1980, vector propagation, in the sweep's wavefront order). For
   each octant ``o`` a cell takes, among itself and its 3 upstream neighbours (the cells one
   step against ``s_o`` on each axis, as in the occlusion sweep), the candidate nearest
   occupied cell ``q`` that is nearest to its own centre. The cost is the squared centre distance in
   units of the smallest cell edge, computed in float32 exactly as the shader does, so the
   integer result (``q`` as a flat index) agrees with the GPU exactly.
3. **Resolve.** Per cell: the nearest of the 8 octants' ``q`` (the Euclidean distance
   transform of the occupancy, up to Danielsson's errors), and of the 8 octants' seed
   triangles the one nearest the cell centre.
4. **Refine.** Each cell also tries its 6 face neighbours' triangles; the field is the exact
   distance from the cell centre to the best triangle found.
5. **Sign.** For a closed mesh, the winding number of each cell centre along its grid row
   toward +x (signed crossings, exact predicates with a symbolic tie rule), negative inside.
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid, N_OCTANTS, OCTANT_SIGNS
from ..distance import metric_vertices, metric_weights
from .voxelize import candidate_pairs

#: Upstream neighbour steps in the flipped frame (every sweep runs toward +x', +y', +z'), in
#: the order the shader tries them: the occlusion sweep's three. The four diagonal neighbours
#: as well changed the refined field's mean error by under 0.001 cell on the shared meshes
#: at 32^3 (numpy, before the GPU passes existed) and cost 2.3x the reads.
UPSTREAM = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]])

#: Cells whose triangles :func:`refine` tries, (dx, dy, dz): the cell and its 6 face
#: neighbours, in the shader's order. All 26 neighbours lowered the max error by 0.1 cell or
#: less on the shared meshes at 32^3 at almost 4x the cost.
REFINE_CELLS = np.array([[0, 0, 0], [-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]])

NONE = -1  # no occupied cell seen yet


def offset_cost(d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Float32 ``(w.x*dx*dx + w.y*dy*dy) + w.z*dz*dz`` of integer offsets ``d`` (..., 3), in the
    shader's order of operations (``precise``: no fused multiply-add), so ties break alike."""
    f = d.astype(np.float32)
    wx, wy, wz = (np.float32(v) for v in w)
    return (wx * f[..., 0] * f[..., 0] + wy * f[..., 1] * f[..., 1]) + wz * f[..., 2] * f[..., 2]


def propagate(occupied: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Nearest occupied cell per octant: (8, nz, ny, nx) int64 flat index ``(z*ny + y)*nx + x``,
    :data:`NONE` where the octant's upstream cone holds no occupied cell."""
    nz, ny, nx = occupied.shape
    out = np.empty((N_OCTANTS, nz, ny, nx), dtype=np.int64)
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    plane = (x + y + z).ravel()
    order = np.argsort(plane, kind="stable")
    starts = np.searchsorted(plane[order], np.arange(nx + ny + nz - 1))
    zf_all, yf_all, xf_all = z.ravel()[order], y.ravel()[order], x.ravel()[order]
    for o in range(N_OCTANTS):
        s = OCTANT_SIGNS[o].astype(np.int64)  # (x, y, z)
        # Work in the flipped frame (x' = x where s.x > 0, else nx-1-x); q is stored as
        # original-frame coordinates, padded by one "outside" layer at index 0 of each axis.
        q = np.full((nz + 1, ny + 1, nx + 1, 3), NONE, dtype=np.int64)
        for k in range(nx + ny + nz - 2):
            sl = slice(starts[k], starts[k + 1])
            zf, yf, xf = zf_all[sl], yf_all[sl], xf_all[sl]
            px = xf if s[0] > 0 else nx - 1 - xf
            py = yf if s[1] > 0 else ny - 1 - yf
            pz = zf if s[2] > 0 else nz - 1 - zf
            p = np.stack([px, py, pz], axis=1)
            best = np.where(occupied[pz, py, px][:, None], p, NONE)
            best_cost = np.where(best[:, 0] >= 0, np.float32(0.0), np.float32(np.inf)).astype(np.float32)
            for step in UPSTREAM:
                cand = q[zf + 1 - step[2], yf + 1 - step[1], xf + 1 - step[0]]
                valid = cand[:, 0] >= 0
                cost = np.where(valid, offset_cost(cand - p, weights), np.float32(np.inf))
                better = cost < best_cost  # strict: earlier candidates win ties
                best = np.where(better[:, None], cand, best)
                best_cost = np.where(better, cost, best_cost)
            q[zf + 1, yf + 1, xf + 1] = best
        inner = q[1:, 1:, 1:]
        flat = (inner[..., 2] * ny + inner[..., 1]) * nx + inner[..., 0]
        flat = np.where(inner[..., 0] >= 0, flat, NONE)
        # Back to the original frame: flip the axes whose sign is -1 (array axes z, y, x).
        axes = tuple(2 - a for a in range(3) if s[a] < 0)
        out[o] = np.flip(flat, axis=axes) if axes else flat
    return out


def point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Exact distance (N,) from points ``p`` (N, 3) to triangles ``tri`` (N, 3, 3), float64.

    Inside the prism over the triangle: the plane distance; else the nearest of the three
    edges (also for triangles of zero area). Mirrors ``pointTriangleDistance`` in
    ``shaders/bake/distance_common.glsl``.
    """
    p = np.asarray(p, dtype=np.float64)
    a, b, c = (np.asarray(tri[:, i], dtype=np.float64) for i in range(3))
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)

    def side(u, v):
        return np.einsum("ij,ij->i", np.cross(v - u, p - u), n)

    inside = (nn > 0) & (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        plane = np.abs(np.einsum("ij,ij->i", p - a, n)) / np.sqrt(nn)

    def seg(u, v):
        e = v - u
        ee = np.einsum("ij,ij->i", e, e)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(ee > 0, np.einsum("ij,ij->i", p - u, e) / ee, 0.0)
        t = np.clip(t, 0.0, 1.0)
        return np.linalg.norm(p - (u + t[:, None] * e), axis=1)

    edges = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return np.where(inside, plane, edges)


def cell_centers_metric(grid: Grid) -> np.ndarray:
    """Cell centres (nz, ny, nx, 3) in units of the smallest cell edge, (x, y, z) order."""
    nx, ny, nz = grid.resolution
    h = np.asarray(grid.cell_size, dtype=np.float64)
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return (np.stack([x, y, z], axis=-1) + 0.5) * (h / h.min())


def seed_triangles(grid: Grid, pairs: tuple[np.ndarray, np.ndarray], metric_verts: np.ndarray,
                   faces: np.ndarray) -> np.ndarray:
    """Per cell (nz, ny, nx) int64 the triangle nearest its centre among those meeting it.

    ``pairs`` = (flat cell index, triangle index) of every (cell, triangle) the voxeliser's
    closed test accepts; :data:`NONE` in unoccupied cells.
    """
    cells, tris = pairs
    centers = cell_centers_metric(grid).reshape(-1, 3)
    d = point_triangle_distance(centers[cells], metric_verts.astype(np.float64)[faces[tris]])
    order = np.lexsort((tris, d, cells))  # by cell, then distance, then triangle index
    cells_sorted = cells[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = cells_sorted[1:] != cells_sorted[:-1]
    out = np.full(grid.n_cells, NONE, dtype=np.int64)
    out[cells_sorted[first]] = tris[order][first]
    nx, ny, nz = grid.resolution
    return out.reshape((nz, ny, nx))


def _orient_tie(e: np.ndarray, dy: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Sign of an edge function at a point moved by (eps, eps^2) in (y, z): exact on ties."""
    # e(p + (t, t^2)) = e(p) - t * dz + t^2 * dy for the edge with direction (dy, dz).
    return np.where(e != 0, np.sign(e), np.where(dz != 0, -np.sign(dz), np.sign(dy)))


def winding(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Winding number (nz, ny, nx) int64 of every cell centre along its row toward +x.

    A triangle whose (y, z) projection holds the row's centre line ``(j+0.5, k+0.5)`` crosses
    it at ``x_hit`` and adds ``sign(n_x)`` to every cell whose centre lies before ``x_hit``.
    The containment test runs in float64 on the float32 grid vertices, exact for them, with a
    symbolic tie rule, so a line through a shared edge or vertex is counted by exactly one
    triangle of a closed mesh. Mirrors ``shaders/bake/distance_winding.comp``.
    """
    nx, ny, nz = grid.resolution
    tri = np.asarray(grid_vertices, dtype=np.float32).astype(np.float64)[faces]
    counts = np.zeros((nz, ny, nx + 1), dtype=np.int64)
    lo = np.maximum(np.ceil(tri[:, :, 1:].min(axis=1) - 0.5).astype(np.int64), 0)
    hi = np.minimum(np.floor(tri[:, :, 1:].max(axis=1) - 0.5).astype(np.int64), [ny - 1, nz - 1])
    ext = np.maximum(hi - lo + 1, 0)
    n_rows = ext[:, 0] * ext[:, 1]
    t_idx = np.repeat(np.arange(len(tri)), n_rows)
    local = np.arange(len(t_idx)) - np.repeat(np.cumsum(n_rows) - n_rows, n_rows)
    j = lo[t_idx, 0] + local % np.maximum(ext[t_idx, 0], 1)
    k = lo[t_idx, 1] + local // np.maximum(ext[t_idx, 0], 1)
    py, pz = j + 0.5, k + 0.5
    t = tri[t_idx]
    area = (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 2] - t[:, 0, 2]) - (t[:, 1, 2] - t[:, 0, 2]) * (t[:, 2, 1] - t[:, 0, 1])
    signs, lam = [], []
    for i0, i1 in ((1, 2), (2, 0), (0, 1)):  # edge opposite vertex i: from i0 to i1
        dy = t[:, i1, 1] - t[:, i0, 1]
        dz = t[:, i1, 2] - t[:, i0, 2]
        e = dy * (pz - t[:, i0, 2]) - dz * (py - t[:, i0, 1])
        signs.append(_orient_tie(e, dy, dz))
        lam.append(e)
    sa = np.sign(area)
    hit = (sa != 0) & (signs[0] == sa) & (signs[1] == sa) & (signs[2] == sa)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_hit = (lam[0] * t[:, 0, 0] + lam[1] * t[:, 1, 0] + lam[2] * t[:, 2, 0]) / area
    kx = np.clip(np.ceil(x_hit[hit] - 0.5), 0, nx).astype(np.int64)
    np.add.at(counts, (k[hit], j[hit], kx), sa[hit].astype(np.int64))
    # Cell i gets every crossing stored at an index > i: a suffix sum.
    suffix = np.cumsum(counts[:, :, ::-1], axis=2)[:, :, ::-1]
    return suffix[:, :, 1:]


def resolve(grid: Grid, nearest: np.ndarray, seed_tri: np.ndarray, metric_verts: np.ndarray,
            faces: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest occupied cell over the octants and, of their seed triangles, the one
    nearest the cell centre: two (nz, ny, nx) int64 arrays (flat cell index, triangle index;
    :data:`NONE` where the grid holds no occupied cell). Ties: the lowest octant wins."""
    nx, ny, nz = grid.resolution
    shape = (nz, ny, nx)
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    p = np.stack([x, y, z], axis=-1)
    best = np.full(shape, NONE, dtype=np.int64)
    best_cost = np.full(shape, np.inf, dtype=np.float32)
    centers = cell_centers_metric(grid).reshape(-1, 3)
    best_tri = np.full(grid.n_cells, NONE, dtype=np.int64)
    best_d = np.full(grid.n_cells, np.inf)
    for o in range(N_OCTANTS):
        q = nearest[o]
        qc = np.stack([q % nx, (q // nx) % ny, q // (nx * ny)], axis=-1)
        cost = np.where(q >= 0, offset_cost(qc - p, weights), np.float32(np.inf))
        better = cost < best_cost
        best = np.where(better, q, best)
        best_cost = np.where(better, cost, best_cost)
        t = np.where(q >= 0, seed_tri.ravel()[np.maximum(q, 0)], NONE).ravel()
        _consider(centers, t, metric_verts, faces, best_d, best_tri)
    return best, best_tri.reshape(shape)


def _consider(centers: np.ndarray, tri_idx: np.ndarray, metric_verts: np.ndarray, faces: np.ndarray,
              best_d: np.ndarray, best_tri: np.ndarray) -> None:
    """Where triangle ``tri_idx`` (per cell, NONE: skip) is strictly nearer than ``best_d``,
    take it (in place)."""
    ok = tri_idx >= 0
    d = np.full(len(tri_idx), np.inf)
    d[ok] = point_triangle_distance(centers[ok], metric_verts.astype(np.float64)[faces[tri_idx[ok]]])
    better = d < best_d
    best_d[better] = d[better]
    best_tri[better] = tri_idx[better]


def refine(grid: Grid, best_tri: np.ndarray, metric_verts: np.ndarray, faces: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Each cell tries the triangles of :data:`REFINE_CELLS` (itself and its face neighbours):
    the exact distance (nz, ny, nx) float64 in units of the smallest cell edge (inf in an
    empty grid) and the triangle (int64) that gives it."""
    nz, ny, nx = best_tri.shape
    centers = cell_centers_metric(grid).reshape(-1, 3)
    padded = np.pad(best_tri, 1, constant_values=NONE)
    d = np.full(grid.n_cells, np.inf)
    tri = np.full(grid.n_cells, NONE, dtype=np.int64)
    for dx, dy, dz in REFINE_CELLS:
        t = padded[1 + dz:1 + dz + nz, 1 + dy:1 + dy + ny, 1 + dx:1 + dx + nx].ravel()
        _consider(centers, t, metric_verts, faces, d, tri)
    return d.reshape(best_tri.shape), tri.reshape(best_tri.shape)


def distance_field(grid: Grid, grid_vertices: np.ndarray, faces: np.ndarray, closed: bool) -> dict:
    """The whole field in numpy, a dict of: ``occupied`` (nz, ny, nx) bool, ``nearest``
    (8, nz, ny, nx), ``seed_tri``, ``nearest_cell``, ``best_tri``, ``refined_tri`` (int64),
    ``occupancy_distance`` (to the nearest occupied cell's centre) and ``distance`` (to the
    refined triangle, negative inside if ``closed``), both float64 in mesh units, and
    ``winding`` (int64; None for an open mesh)."""
    cells, tris = candidate_pairs(grid, grid_vertices, faces)
    nx, ny, nz = grid.resolution
    occupied = np.zeros(grid.n_cells, dtype=bool)
    occupied[cells] = True
    occupied = occupied.reshape((nz, ny, nx))
    weights = metric_weights(grid)
    nearest = propagate(occupied, weights)
    mv = metric_vertices(grid, grid_vertices)
    seed = seed_triangles(grid, (cells, tris), mv, faces)
    best, best_tri = resolve(grid, nearest, seed, mv, faces, weights)
    refined, refined_tri = refine(grid, best_tri, mv, faces)
    unit = float(np.min(grid.cell_size))
    qc = np.stack([best % nx, (best // nx) % ny, best // (nx * ny)], axis=-1)
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    occ_cost = offset_cost(qc - np.stack([x, y, z], -1), weights).astype(np.float64)
    occ_dist = np.where(best >= 0, np.sqrt(occ_cost), np.inf)
    wind = winding(grid, grid_vertices, faces) if closed else None
    dist = refined * unit
    if wind is not None:
        dist = np.where(wind != 0, -dist, dist)
    return {"occupied": occupied, "nearest": nearest, "seed_tri": seed, "nearest_cell": best,
            "best_tri": best_tri, "refined_tri": refined_tri, "occupancy_distance": occ_dist * unit,
            "distance": dist, "winding": wind}
