"""The baseline users would otherwise pick: a ray-cast volume bake through Embree.

Each cell centre casts ``rays`` directions spread evenly over the sphere (a Fibonacci set,
turned by a seeded random rotation per cell so cells do not share one pattern). The hit
fraction is ``W``; the mean of the unit directions of the rays that hit, ``D``, points toward
the occluders. Cells store ``(D * W / max(|D|, DIRECTION_EPSILON), W)``, the sweep's encoding,
so the same evaluation applies.
"""

from __future__ import annotations

import math
import time
from typing import Any, Union

import numpy as np

from ..grid import DIRECTION_EPSILON, Resolution
from ..groundtruth import any_hit, embree_intersector, face_normals
from ..mesh import MeshSource, load_mesh
from ..options import BakeOptions
from ..volume import AOVolume


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly even unit directions (n, 3) (the spherical Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniformly random rotation matrices (n, 3, 3), from unit quaternions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)


def front_hits(intersector, normals: np.ndarray, origins: np.ndarray, directions: np.ndarray,
               chunk: int = 1 << 20) -> np.ndarray:
    """Whether each ray's first hit is a front face (face normal against the ray); (N,) bool."""
    out = np.zeros(len(origins), dtype=bool)
    for s in range(0, len(origins), chunk):
        d = directions[s:s + chunk]
        tri = intersector.intersects_first(origins[s:s + chunk], d)
        hit = tri >= 0
        out[s:s + chunk][hit] = np.einsum("ni,ni->n", normals[tri[hit]], d[hit]) < 0.0
    return out


def bake_raycast(mesh: MeshSource, options: Union[BakeOptions, Resolution, None] = None, rays: int = 64, *,
                 seed: int = 0, front_only: bool = False, cells_per_chunk: int = 8192,
                 **overrides: Any) -> AOVolume:
    """Ray-cast bake on the grid :func:`aogpu.bake` would use; ``timings['total']`` in seconds.

    ``front_only`` counts a ray as blocked only when the first face it meets faces the cell
    (the one-sided analogue of the sweep's seeds): cells inside a closed model then stay open
    instead of reading 1, which trilinear lookups near the surface would mix in.
    The time covers building Embree's BVH, casting and encoding, not loading the mesh.
    """
    m = load_mesh(mesh)
    opts = BakeOptions.resolve(options, **overrides)
    grid = opts.grid(m)
    t0 = time.perf_counter()
    intersector = embree_intersector(m)
    normals = face_normals(m)
    base = fibonacci_sphere(rays)
    rng = np.random.default_rng(seed)
    centers = grid.cell_centers().reshape(-1, 3)
    data = np.zeros((len(centers), 4), dtype=np.float64)
    for s in range(0, len(centers), cells_per_chunk):
        c = centers[s:s + cells_per_chunk]
        dirs = np.einsum("nij,rj->nri", random_rotations(len(c), rng), base)
        cast = front_hits if front_only else (lambda i, _n, o, d: any_hit(i, o, d))
        hit = cast(intersector, normals, np.repeat(c, rays, axis=0), dirs.reshape(-1, 3)).reshape(len(c), rays)
        w = hit.mean(axis=1)
        d = np.einsum("nr,nri->ni", hit, dirs) / rays
        length = np.linalg.norm(d, axis=1)
        data[s:s + len(c), :3] = d * (w / np.maximum(length, DIRECTION_EPSILON))[:, None]
        data[s:s + len(c), 3] = w
    seconds = time.perf_counter() - t0
    settings = {"method": "raycast", "rays": int(rays), "seed": int(seed), "front_only": bool(front_only),
                "eps": None if opts.explicit_bounds else float(opts.eps), "mesh": m.name, "mesh_sha256": m.digest,
                "faces": int(len(m.faces))}
    return AOVolume(data=data.reshape(grid.shape + (4,)).astype(np.float32), bounds=grid.bounds.copy(),
                    settings=settings, timings={"total": seconds})
