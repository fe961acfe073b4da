"""Mesh input: load anything trimesh reads, or take arrays, and validate it."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np

from .errors import MeshError

#: A triangle whose area is at most this fraction of the squared box diagonal counts as
#: zero-area and is dropped: it covers no sky, and its normal is undefined.
DEGENERATE_AREA_FRACTION = 1e-14

#: Largest coordinate magnitude accepted: products of two stay far inside float64's range.
MAX_COORDINATE = 1e150

MeshSource = Union[str, os.PathLike, "trimesh.Trimesh", "trimesh.Scene", tuple, "Mesh"]  # noqa: F821


@dataclass(frozen=True)
class Mesh:
    """A validated triangle mesh.

    ``vertices`` is (V, 3) float64 and ``faces`` (F, 3) int64, every face with non-zero area.
    ``dropped_faces`` counts the zero-area triangles removed on input. ``normals`` (F, 3) are
    the unit face normals (right-handed winding), computed once on validation.
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "mesh"
    dropped_faces: int = 0
    normals: np.ndarray | None = field(default=None, repr=False, compare=False)
    box: np.ndarray | None = field(default=None, repr=False, compare=False)
    _digest: list = field(default_factory=list, repr=False, compare=False)

    @property
    def triangles(self) -> np.ndarray:
        """Corner positions, (F, 3, 3) float64."""
        return self.vertices[self.faces]

    @property
    def bounds(self) -> np.ndarray:
        """Tight box of the vertices used by faces, (2, 3) float64."""
        if self.box is not None:
            return self.box.copy()
        used = self.vertices[np.unique(self.faces)]
        return np.stack([used.min(axis=0), used.max(axis=0)])

    @property
    def digest(self) -> str:
        """SHA-256 of the vertex and face bytes: a key for caches."""
        if not self._digest:
            h = hashlib.sha256()
            h.update(np.ascontiguousarray(self.vertices).tobytes())
            h.update(np.ascontiguousarray(self.faces).tobytes())
            self._digest.append(h.hexdigest())
        return self._digest[0]


def _from_trimesh(obj: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh  # lazy: a heavy third-party import (~0.15 s) only mesh files and objects need

    if isinstance(obj, trimesh.Scene):
        # Flatten with each node's transform applied.
        geoms = [g for g in obj.dump(concatenate=False) if isinstance(g, trimesh.Trimesh)]
        if not geoms:
            raise MeshError(f"{name}: no triangles found; the file holds no triangle meshes")
        obj = trimesh.util.concatenate(geoms)
    if not isinstance(obj, trimesh.Trimesh):
        raise MeshError(
            f"{name}: loaded as {type(obj).__name__}, not a triangle mesh; "
            "give a file with faces (OBJ, PLY, STL, OFF, GLB/glTF)"
        )
    return np.asarray(obj.vertices), np.asarray(obj.faces)


def _describe_load_failure(exc: BaseException) -> str:
    """The most telling first line in an exception chain from trimesh.

    For binary data in a text format trimesh ends in an ImportError of an optional charset
    detector, which says nothing about the file; the exception it was handling does.
    """
    chain = []
    e: BaseException | None = exc
    while e is not None and len(chain) < 8:
        chain.append(e)
        e = e.__cause__ or e.__context__
    for e in chain:
        if isinstance(e, (ImportError, UnicodeDecodeError)):
            continue
        text = str(e).strip()
        return text.splitlines()[0] if text else type(e).__name__
    if any(isinstance(e, UnicodeDecodeError) for e in chain):
        return "binary data where text was expected"
    return type(exc).__name__


def _load_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import trimesh  # lazy: a heavy third-party import (~0.15 s) only mesh files and objects need

    if not path.exists():
        raise MeshError(f"mesh file not found: {path}")
    if path.is_dir():
        raise MeshError(f"mesh path is a directory, not a file: {path}")
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise MeshError(f"cannot read mesh file {path}: {exc.strerror or exc}") from None
    if path.stat().st_size == 0:
        raise MeshError(f"mesh file {path} is empty (0 bytes); give a complete mesh file")
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        msg = _describe_load_failure(exc)
        raise MeshError(
            f"cannot load {path} as a mesh ({msg}); check that it is a complete "
            "OBJ, PLY, STL, OFF or GLB/glTF file"
        ) from None
    return _from_trimesh(loaded, str(path))


def load_mesh(source: MeshSource) -> Mesh:
    """Load and validate a mesh from a path, a trimesh object, or ``(vertices, faces)``.

    Raises :class:`MeshError` for a missing or unreadable file, no triangles, non-finite
    coordinates or out-of-range face indices. Zero-area triangles are dropped and counted.
    """
    if isinstance(source, Mesh):
        return source
    name = "mesh"
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        name = path.stem
        vertices, faces = _load_file(path)
    elif isinstance(source, tuple):
        if len(source) != 2:
            raise MeshError(f"mesh arrays must be a (vertices, faces) pair, got {len(source)} items")
        vertices, faces = source
    else:
        try:
            import trimesh  # lazy: a heavy third-party import (~0.15 s)
        except ImportError:  # pragma: no cover - trimesh is a dependency
            trimesh = None
        if trimesh is not None and isinstance(source, (trimesh.Trimesh, trimesh.Scene)):
            vertices, faces = _from_trimesh(source, "mesh")
        else:
            raise MeshError(
                f"cannot use a {type(source).__name__} as a mesh; give a path, a trimesh.Trimesh "
                "or a (vertices, faces) pair"
            )
    return _validate(vertices, faces, name)


def _validate(vertices: Any, faces: Any, name: str) -> Mesh:
    try:
        v = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(f"{name}: vertices are not numeric") from None
    try:
        f_raw = np.asarray(faces)
    except (TypeError, ValueError):
        raise MeshError(f"{name}: faces are not an integer array") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{name}: vertices must have shape (V, 3), got {v.shape}")
    if f_raw.size == 0:
        raise MeshError(f"{name}: the mesh has no triangles; a bake needs at least one face")
    if f_raw.ndim != 2 or f_raw.shape[1] != 3:
        raise MeshError(f"{name}: faces must have shape (F, 3) triangles, got {f_raw.shape}")
    if not np.issubdtype(f_raw.dtype, np.integer):
        if not (np.issubdtype(f_raw.dtype, np.floating) and np.all(np.isfinite(f_raw))
                and np.all(f_raw == np.round(f_raw))):
            raise MeshError(f"{name}: face indices must be integers")
    f = f_raw.astype(np.int64)
    bad = (f < 0) | (f >= len(v))
    if bad.any():
        first = int(np.argwhere(bad.any(axis=1))[0, 0])
        raise MeshError(
            f"{name}: {int(bad.any(axis=1).sum())} faces index vertices outside 0..{len(v) - 1} "
            f"(first: face {first} = {f[first].tolist()}); fix the face indices"
        )
    used = v[np.unique(f)]
    if not np.all(np.isfinite(used)):
        n_bad = int((~np.isfinite(used)).any(axis=1).sum())
        raise MeshError(
            f"{name}: {n_bad} vertices used by faces have NaN or Inf coordinates; "
            "remove or repair them"
        )
    biggest = float(np.abs(used).max())
    if biggest > MAX_COORDINATE:
        raise MeshError(
            f"{name}: coordinates reach {biggest:.3g}, beyond +-{MAX_COORDINATE:.0e} where float64 "
            "geometry overflows; rescale the mesh"
        )
    # Areas relative to the squared box diagonal, on coordinates divided by the box's largest
    # side, so a mesh at 1e-200 or 1e100 scale neither underflows to "zero area" nor overflows.
    lo, hi = used.min(axis=0), used.max(axis=0)
    side = float((hi - lo).max())
    if side == 0.0:
        raise MeshError(f"{name}: all {len(f)} triangles have zero area; nothing can occlude")
    with np.errstate(invalid="ignore", over="ignore"):  # unused non-finite vertices stay unused
        scaled = (v - lo) / side
    cross = triangle_cross(scaled, f)
    area2 = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    diag2 = float(np.sum(((hi - lo) / side) ** 2))
    keep = area2 > 2.0 * DEGENERATE_AREA_FRACTION * diag2
    if not keep.any():
        raise MeshError(f"{name}: all {len(f)} triangles have zero area; nothing can occlude")
    normals = cross[keep] / area2[keep, None]
    faces = f[keep]
    kept = v[np.unique(faces)]
    box = np.stack([kept.min(axis=0), kept.max(axis=0)])
    return Mesh(vertices=v, faces=faces, name=name, dropped_faces=int((~keep).sum()), normals=normals, box=box)


def triangle_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(b - a) x (c - a)`` per face, (F, 3) float64 (written out: np.cross is slow)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    e1 = b - a
    e2 = c - a
    return np.stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1],
                     e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                     e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]], axis=1)
