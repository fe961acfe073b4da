"""Mesh preparation for drawing: crease-aware normals, and guessing which axis is up."""

from __future__ import annotations

import math

import numpy as np

from ..mesh import Mesh
from .transforms import UP_AXES

#: Faces meeting at a shared vertex at more than this angle keep separate normals (a crease).
CREASE_DEGREES = 35.0


def corner_normals(vertices: np.ndarray, faces: np.ndarray, crease_degrees: float = CREASE_DEGREES) -> np.ndarray:
    """Unit normal per face corner, (F, 3, 3): the area-weighted mean of the normals of the
    faces around the corner's vertex that bend less than ``crease_degrees`` from its face."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])       # length = 2 * area
    unit = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    corner_v = faces.ravel()
    corner_f = np.repeat(np.arange(len(faces)), 3)
    order = np.argsort(corner_v, kind="stable")
    sorted_v = corner_v[order]
    starts = np.flatnonzero(np.r_[True, sorted_v[1:] != sorted_v[:-1]])
    counts = np.diff(np.r_[starts, len(sorted_v)])
    group = np.repeat(np.arange(len(starts)), counts)                 # group of each sorted corner
    per = counts[group]                                               # pairs each corner makes
    a = np.repeat(np.arange(len(order)), per)
    offset = np.arange(len(a)) - np.repeat(np.cumsum(per) - per, per)
    b = starts[group[a]] + offset
    ca, cb = order[a], order[b]
    fa, fb = corner_f[ca], corner_f[cb]
    keep = np.einsum("ij,ij->i", unit[fa], unit[fb]) >= math.cos(math.radians(crease_degrees))
    out = np.zeros((len(corner_v), 3))
    np.add.at(out, ca[keep], fn[fb[keep]])
    length = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.where(length > 0, out / np.maximum(length, 1e-300), unit[corner_f])
    return out.reshape(-1, 3, 3)


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = np.unique(points, axis=0)
    if len(pts) < 3:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _inside_distance(poly: np.ndarray, c: np.ndarray) -> float:
    """Distance from ``c`` to the edge of the counter-clockwise polygon, negative outside."""
    if len(poly) < 3:
        return -math.inf
    e = np.roll(poly, -1, axis=0) - poly
    inward = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    return float(np.min(np.einsum("ij,ij->i", c - poly, inward)))


def up_scores(mesh: Mesh) -> dict:
    """How steadily the mesh would stand on each axis-aligned base: for each candidate up
    axis, the distance of the centre of surface area inside the support polygon (vertices
    within 1% of the lowest), over the centre's height. Positive = it stands."""
    v = mesh.vertices[np.unique(mesh.faces)]
    tri = mesh.triangles
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centre = (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()
    extent = v.max(axis=0) - v.min(axis=0)
    scores = {}
    for name in UP_AXES:
        axis = "xyz".index(name[-1])
        sign = -1.0 if name.startswith("-") else 1.0
        height = v[:, axis] * sign
        base = height.min()
        support = v[height <= base + 0.01 * extent[axis]]
        others = [k for k in range(3) if k != axis]
        inside = _inside_distance(_hull_2d(support[:, others]), centre[others])
        lift = centre[axis] * sign - base
        scores[name] = inside / lift if lift > 0 else -math.inf
    return scores


def choose_up(mesh: Mesh) -> str:
    """The ``auto`` up axis: the axis the mesh stands on most steadily (:func:`up_scores`).
    A mesh that stands on none (a plant whose stems meet in a point) gets the axis along
    which its surface area sits furthest from the box centre, that end up; ties go to y."""
    scores = up_scores(mesh)
    best = max(UP_AXES, key=lambda k: (scores[k], k == "y"))
    if scores[best] > 0.0:
        return best
    v = mesh.vertices[np.unique(mesh.faces)]
    tri = mesh.triangles
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centre = (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()
    lo, hi = v.min(axis=0), v.max(axis=0)
    lean = (centre - (lo + hi) / 2) / (hi - lo)                   # in [-0.5, 0.5] per axis
    axis = int(np.argmax(np.abs(lean)))
    if abs(lean[axis]) < 0.05:
        return "y"
    return ("-" if lean[axis] < 0 else "") + "xyz"[axis]
