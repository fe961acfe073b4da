"""Mesh input: load anything trimesh reads, or take arrays, and validate it.

A :class:`Mesh` is the prepared form: validated once, baked any number of times (the bake
keeps its GPU upload per grid on the context, see ``Context.keep``). A ``trimesh.Trimesh``
passed again unchanged maps to the same Mesh through trimesh's own modification-tracked
hash, so a loop over ``aogpu.bake(tm, ...)`` validates once. Plain OBJ files are read
without importing trimesh (:mod:`aogpu.objfast`).
"""

from __future__ import annotations

import hashlib
import os
import threading
import weakref
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from .errors import MeshError
from .objfast import material_library, read_plain_obj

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
    #: Area-weighted mean of the mesh's own colours, linear RGB in [0, 1] (None: it has none),
    #: and where it came from: ``vertex colours``, ``face colours`` or ``texture``.
    albedo: tuple | None = field(default=None, repr=False, compare=False)
    albedo_source: str | None = field(default=None, repr=False, compare=False)

    @property
    def triangles(self) -> np.ndarray:
        """Corner positions, (F, 3, 3) float64."""
        return gather(self.vertices, self.faces)

    @property
    def bounds(self) -> np.ndarray:
        """Tight box of the vertices used by faces, (2, 3) float64."""
        if self.box is not None:
            return self.box.copy()
        mask = np.zeros(len(self.vertices), dtype=bool)
        mask[self.faces.ravel()] = True
        return np.stack(column_extremes(self.vertices[mask]))

    @property
    def digest(self) -> str:
        """SHA-256 of the vertex and face bytes: a key for caches."""
        if not self._digest:
            h = hashlib.sha256()
            h.update(np.ascontiguousarray(self.vertices).tobytes())
            h.update(np.ascontiguousarray(self.faces).tobytes())
            self._digest.append(h.hexdigest())
        return self._digest[0]


def _from_trimesh(obj: Any, name: str) -> tuple[np.ndarray, np.ndarray, Any]:
    import trimesh  # lazy: a heavy third-party import (~0.15 s) only mesh files and objects need

    colour = mean_colour(obj)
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
    return np.asarray(obj.vertices), np.asarray(obj.faces), colour


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear reflectance (the IEC 61966-2-1 curve)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _face_colours(geom: Any) -> tuple[np.ndarray, str] | None:
    """Linear RGB per face (F, 3) of one trimesh geometry's own colours, or None."""
    import trimesh

    visual = getattr(geom, "visual", None)
    kind = getattr(visual, "kind", None)
    try:
        if kind == "texture":
            material = getattr(visual, "material", None)
            placeholder = np.asarray(trimesh.visual.material.color_image())
            image = getattr(material, "image", None)
            # trimesh gives an OBJ with UVs but no material a 2x2 grey placeholder image: not a colour.
            if image is not None and np.array_equal(np.asarray(image), placeholder):
                return None
            try:
                corners = np.asarray(visual.to_color().vertex_colors)[:, :3] / 255.0
            except TypeError:
                # A material of one colour and no image (an MTL's Kd without map_Kd): trimesh
                # has nothing to sample and raises. Kd is a reflectance, linear already;
                # trimesh keeps it as 8 bits. (A glTF base colour without a texture fails
                # otherwise and still gives no colour.)
                main = getattr(material, "main_color", None)
                if main is None:
                    return None
                rgb = np.asarray(main, dtype=np.float64)[:3] / 255.0
                return np.tile(rgb, (len(geom.faces), 1)), "material colour"
            return srgb_to_linear(corners)[geom.faces].mean(axis=1), "texture"
        if kind == "vertex":
            corners = np.asarray(visual.vertex_colors)[:, :3] / 255.0
            return srgb_to_linear(corners)[geom.faces].mean(axis=1), "vertex colours"
        if kind == "face":
            return srgb_to_linear(np.asarray(visual.face_colors)[:, :3] / 255.0), "face colours"
    except (AttributeError, IndexError, TypeError, ValueError):  # a visual trimesh cannot sample
        return None
    return None


def mean_colour(obj: Any) -> tuple[tuple[float, float, float], str] | None:
    """Area-weighted mean of a trimesh object's vertex, face or texture colours (linear RGB,
    averaged after decoding sRGB), or of its materials' single colours (linear), and its
    source; None when it has none. In a scene, parts without colours count as
    :data:`DEFAULT_ALBEDO`."""
    import trimesh

    geoms = ([g for g in obj.dump(concatenate=False) if isinstance(g, trimesh.Trimesh)]
             if isinstance(obj, trimesh.Scene) else [obj])
    total, acc, sources = 0.0, np.zeros(3), []
    for g in geoms:
        try:
            # Huge or degenerate coordinates overflow to inf/NaN areas; the finiteness check
            # below refuses such a mean, so the warnings say nothing new.
            with np.errstate(over="ignore", invalid="ignore"):
                area = np.asarray(g.area_faces, dtype=np.float64)
        except (AttributeError, ValueError):
            continue
        found = _face_colours(g)
        colours = np.tile(DEFAULT_ALBEDO, (len(area), 1)) if found is None else found[0]
        if found is not None:
            sources.append(found[1])
        with np.errstate(over="ignore", invalid="ignore"):
            total += float(area.sum())
            acc += (area[:, None] * colours).sum(axis=0)
    if not sources or not total > 0.0 or not np.all(np.isfinite(acc)):
        return None
    mean = np.clip(acc / total, 0.0, 1.0)  # a mean of values in [0, 1]; the clip only absorbs rounding
    return tuple(float(v) for v in mean), " + ".join(sorted(set(sources)))


#: Albedo of a mesh with no colours of its own and no ``albedo`` option: a mid grey
#: reflectance, linear RGB.
DEFAULT_ALBEDO = (0.5, 0.5, 0.5)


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


def _library_found(obj: Path, library: Optional[str]) -> bool:
    """Whether trimesh may find the material library an OBJ names (its ``mtllib`` name): its
    colours or textures are the mesh's albedo, which trimesh reads. Its resolver tries the
    name beside the file, without a leading slash, and the bare file name; a name the file
    system cannot even look up counts as found, for trimesh to decide."""
    if not library:
        return False
    names = (library, library.lstrip("/"), os.path.basename(library))
    try:
        return any(name and (obj.parent / name).exists() for name in names)
    except (OSError, ValueError):  # too long, not permitted, an embedded NUL
        return True


def _load_file(path: Path) -> tuple[np.ndarray, np.ndarray, Any]:
    if not path.exists():
        raise MeshError(f"mesh file not found: {path}")
    if path.is_dir():
        raise MeshError(f"mesh path is a directory, not a file: {path}")
    try:
        with open(path, "rb") as fh:
            data = fh.read() if path.suffix.lower() == ".obj" else b""
    except OSError as exc:
        raise MeshError(f"cannot read mesh file {path}: {exc.strerror or exc}") from None
    if path.stat().st_size == 0:
        raise MeshError(f"mesh file {path} is empty (0 bytes); give a complete mesh file")
    plain = read_plain_obj(data) if data else None
    if plain is not None and not _library_found(path, material_library(data)):
        # Such a file has no colours: with no library, or a missing one, trimesh finds none.
        return plain[0], plain[1], None
    # Imported here, not at the top: trimesh takes ~0.15 s to import, which a bake of a
    # plain OBJ (the common case) never needs.
    import trimesh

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
    if type(source).__name__ == "Trimesh":  # an isinstance test would import trimesh
        return _prepared_trimesh(source)
    name = "mesh"
    colour = None
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        name = path.stem
        vertices, faces, colour = _load_file(path)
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
            vertices, faces, colour = _from_trimesh(source, "mesh")
        else:
            raise MeshError(
                f"cannot use a {type(source).__name__} as a mesh; give a path, a trimesh.Trimesh "
                "or a (vertices, faces) pair"
            )
    mesh = _validate(vertices, faces, name)
    if colour is not None:
        mesh = replace(mesh, albedo=colour[0], albedo_source=colour[1])
    return mesh


#: Alias of :func:`load_mesh` under the name the docs use: validate once, bake many times.
prepare = load_mesh

#: id(trimesh) -> (weak reference to it, its hash when prepared, the Mesh).
_PREPARED: dict[int, tuple[weakref.ref, int, Mesh]] = {}
_PREPARED_LOCK = threading.Lock()


def _prepared_trimesh(tm: Any) -> Mesh:
    """The Mesh of a ``trimesh.Trimesh``, validated again only when it changed.

    ``hash(tm)`` is trimesh's content hash, cached per array and recomputed only after a
    tracked modification (0.01 ms when unchanged; about 8 ms the first time for the
    69k-face bunny). Edits that bypass trimesh's tracking (writing through a plain
    ``np.ndarray`` view of its arrays) are not seen, as trimesh's own caches don't see them.
    """
    import trimesh  # already imported by whoever made ``tm``

    if not isinstance(tm, trimesh.Trimesh):
        raise MeshError(f"cannot use a {type(tm).__name__} as a mesh; give a path, a trimesh.Trimesh "
                        "or a (vertices, faces) pair")
    version = hash(tm)
    key = id(tm)
    with _PREPARED_LOCK:
        entry = _PREPARED.get(key)
    if entry is not None and entry[0]() is tm and entry[1] == version:
        return entry[2]
    vertices, faces, colour = _from_trimesh(tm, "mesh")
    mesh = _validate(vertices, faces, "mesh")
    if colour is not None:
        mesh = replace(mesh, albedo=colour[0], albedo_source=colour[1])
    ref = weakref.ref(tm, lambda _ref, key=key: _forget(key, _ref))
    with _PREPARED_LOCK:
        _PREPARED[key] = (ref, version, mesh)
    return mesh


def _forget(key: int, ref: weakref.ref) -> None:
    with _PREPARED_LOCK:
        entry = _PREPARED.get(key)
        if entry is not None and entry[0] is ref:
            del _PREPARED[key]


def _validate(vertices: Any, faces: Any, name: str) -> Mesh:
    # One vectorised pass per check and no sort or unique: "used" vertices are a boolean
    # mask scattered from the face indices (O(F)), not np.unique (O(F log F); it was ~30 ms
    # of a 69k-face bake).
    try:
        v = np.array(vertices, dtype=np.float64)  # a copy: the Mesh owns (and freezes) its arrays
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
    f = f_raw.astype(np.int64)  # always a copy
    lo_index, hi_index = int(f.min()), int(f.max())
    if lo_index < 0 or hi_index >= len(v):
        bad = (f < 0) | (f >= len(v))
        first = int(np.argwhere(bad.any(axis=1))[0, 0])
        raise MeshError(
            f"{name}: {int(bad.any(axis=1).sum())} faces index vertices outside 0..{len(v) - 1} "
            f"(first: face {first} = {f[first].tolist()}); fix the face indices"
        )
    used_mask = _used(f, len(v))
    all_used = bool(used_mask.all())
    used = v if all_used else v[used_mask]
    lo, hi = column_extremes(used)  # NaN propagates: one finiteness test below
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        n_bad = int((~np.isfinite(used)).any(axis=1).sum())
        raise MeshError(
            f"{name}: {n_bad} vertices used by faces have NaN or Inf coordinates; "
            "remove or repair them"
        )
    biggest = float(max(np.abs(lo).max(), np.abs(hi).max()))
    if biggest > MAX_COORDINATE:
        raise MeshError(
            f"{name}: coordinates reach {biggest:.3g}, beyond +-{MAX_COORDINATE:.0e} where float64 "
            "geometry overflows; rescale the mesh"
        )
    # Areas relative to the squared box diagonal, on coordinates divided by the box's largest
    # side, so a mesh at 1e-200 or 1e100 scale neither underflows to "zero area" nor overflows.
    side = float((hi - lo).max())
    if side == 0.0:
        raise MeshError(f"{name}: all {len(f)} triangles have zero area; nothing can occlude")
    with np.errstate(invalid="ignore", over="ignore"):  # unused non-finite vertices stay unused
        scaled = (v - lo) / side
    cross = triangle_cross(scaled, f)
    area2 = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    diag2 = float(np.sum(((hi - lo) / side) ** 2))
    keep = area2 > 2.0 * DEGENERATE_AREA_FRACTION * diag2
    n_kept = int(np.count_nonzero(keep))
    if n_kept == 0:
        raise MeshError(f"{name}: all {len(f)} triangles have zero area; nothing can occlude")
    if n_kept == len(f):
        normals, faces_kept, box = cross, f, np.stack([lo, hi])
        normals /= area2[:, None]
    else:
        normals = cross[keep] / area2[keep, None]
        faces_kept = f[keep]
        box = np.stack(column_extremes(v[_used(faces_kept, len(v))]))
    for a in (v, faces_kept, normals, box):
        a.setflags(write=False)
    return Mesh(vertices=v, faces=faces_kept, name=name, dropped_faces=len(f) - n_kept, normals=normals,
                box=box)


def _used(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) bool: the vertices some face uses (a scatter, no sort)."""
    mask = np.zeros(n_vertices, dtype=bool)
    mask[faces.ravel()] = True
    return mask


def column_extremes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis minimum and maximum of (N, 3) points, each (3,). (A reduction over axis 0 of an
    (N, 3) array runs an inner loop of 3 and is ~20x slower than over contiguous columns.)"""
    columns = np.ascontiguousarray(points.T)
    return columns.min(axis=1), columns.max(axis=1)


def gather(vertices: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``vertices[index]`` with index of any shape: np.take, ~10x faster than fancy indexing
    with a 2D index on numpy 2.x, same values."""
    return np.take(vertices, index, axis=0)


def triangle_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(b - a) x (c - a)`` per face, (F, 3) float64 (written out: np.cross is slow).

    Computed on contiguous per-axis arrays (a strided (F, 3) slice costs several times more
    per element); every element sees the same float64 operations either way."""
    columns = np.ascontiguousarray(vertices.T)  # (3, V)
    corners = np.ascontiguousarray(faces.T)  # (3, F)
    (ax, bx, cx), (ay, by, cy), (az, bz, cz) = (np.take(col, corners) for col in columns)
    e1x, e1y, e1z = bx - ax, by - ay, bz - az
    e2x, e2y, e2z = cx - ax, cy - ay, cz - az
    return np.stack([e1y * e2z - e1z * e2y,
                     e1z * e2x - e1x * e2z,
                     e1x * e2y - e1y * e2x], axis=1)
