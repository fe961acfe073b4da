"""A fast reader for plain Wavefront OBJ files, so ``aogpu bake mesh.obj`` need not import trimesh.

Importing trimesh costs about 0.15 s and its OBJ parser about 0.3 s on the 69k-face bunny;
this reader takes 30-80 ms (by machine). It accepts only files whose every line is ``v X Y Z``,
``vt ...`` or ``vn ...`` (numbers only), ``f A B C`` (three corners, each a positive 1-based
index, or all of the file's corners ``v/vt``, all ``v//vn`` or all ``v/vt/vn``), one
``mtllib`` and one ``usemtl`` line before the faces, a ``#`` comment or empty. For files
without texture coordinates and normals it returns exactly what ``trimesh.load(path,
process=False)`` gives (same float parser, same dropping of vertices no face uses; a test
compares the two). With them it returns the same triangles in the same order, with the file's
own vertices: trimesh splits a vertex wherever it has two texture coordinates or normals,
which the bake, having no use for either, does not need. A material library that exists is
left to trimesh by the caller (:func:`material_library`; its colours are the mesh's albedo).
Anything else -- quads, groups, several materials, negative indices -- returns ``None`` and
the caller falls back to trimesh.
"""

from __future__ import annotations

import warnings
from typing import Optional

import numpy as np

_NEWLINE, _SPACE = 10, 32


def read_plain_obj(data: bytes) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """``(vertices (V, 3) float64, faces (F, 3) int64)`` of a plain OBJ, else ``None``.

    Plain here also means laid out as such files are written: one block of ``v``, ``vt`` and
    ``vn`` lines (in any order), then every ``f`` line, values separated by single spaces;
    comments and empty lines only before, between and after the two blocks, and the material
    lines before the faces. Texture coordinates and normals are checked (numbers only, indices
    in range) and not kept.
    Every check is a byte-string scan or one numpy pass; nothing loops over lines in Python.
    """
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
        if b"\r" in data:
            return None
    if b"\\\n" in data:  # trimesh joins continued lines first
        return None
    # One material library and one material at most, each on a line of its own: trimesh acts
    # on the first "mtllib" even in a comment, and groups faces by material.
    n_mtllib, n_usemtl = data.count(b"mtllib"), data.count(b"usemtl")
    if n_mtllib > 1 or n_usemtl > 1:
        return None
    text = b"\n" + data.strip() + b"\n"
    for key, n in ((b"mtllib", n_mtllib), (b"usemtl", n_usemtl)):
        if n and text.count(b"\n" + key + b" ") != 1:
            return None
    n_v, n_f = text.count(b"\nv "), text.count(b"\nf ")
    if n_v < 3 or n_f == 0:
        return None
    first_v, first_f = text.find(b"\nv "), text.find(b"\nf ")  # the newline before each
    # Texture coordinates and normals before the faces (anywhere else the layout checks below
    # refuse the file), counted only where there are any: a plain file pays one scan of its
    # vertex lines for them.
    n_vt = n_vn = 0
    if text.count(b"\nv", 0, first_f) != n_v:
        n_vt, n_vn = text.count(b"\nvt ", 0, first_f), text.count(b"\nvn ", 0, first_f)
    end_v = text.find(b"\n", text.rfind(b"\nv ") + 1)  # the newline after the last v line
    end_f = text.find(b"\n", text.rfind(b"\nf ") + 1)
    # The vertex data: one block of v, vt and vn lines, in any order, before the faces.
    first_data, end_data = first_v, end_v
    for key, n in ((b"\nvt ", n_vt), (b"\nvn ", n_vn)):
        if n:
            first_data = min(first_data, text.find(key))
            end_data = max(end_data, text.find(b"\n", text.rfind(key) + 1))
    if first_f < end_data:
        return None
    block = text[first_data:end_data + 1]
    if b"-e" in block or b"+e" in block:
        return None  # trimesh rewrites these in the vertex data first
    v_chunk = text[first_v:end_v + 1] if n_vt or n_vn else block
    f_chunk = text[first_f:end_f + 1]
    # Only v, vt and vn lines in the vertex data, only f lines in the f chunk, only comments,
    # empty lines and the material lines before and between the blocks, and comments after.
    if f_chunk.count(b"\n") - 1 != n_f:
        return None
    if (n_vt or n_vn) and block.count(b"\n") - 1 != n_v + n_vt + n_vn:
        return None
    if v_chunk.count(b"\n") - 1 != n_v:
        if not (n_vt or n_vn):
            return None
        v_chunk = _v_lines(block)  # v lines between vt and vn lines
    if not (_comments(text[:first_data + 1], True) and _comments(text[end_data:first_f + 1], True)
            and _comments(text[end_f:])):
        return None
    # Only the bytes of decimal numbers (and the keywords) appear in the data lines.
    if v_chunk.translate(None, b"0123456789.-+eE v\n"):
        return None
    if n_vt or n_vn:
        # Numbers trimesh parses too (it refuses a file where they are not), one a space.
        extra = _v_lines(block, v=False).replace(b"\nvt ", b"\n").replace(b"\nvn ", b"\n")
        if extra.translate(None, b"0123456789.-+eE \n") or b"  " in extra or b" \n" in extra:
            return None
        if _fromstring(extra, np.float64).size != extra.count(b" ") + n_vt + n_vn:  # a value more than spaces a line
            return None
    if f_chunk.translate(None, b"0123456789/ f\n"):
        return None
    kinds = _corner_form(f_chunk, n_f)
    if kinds is None:
        return None
    per_corner = [{"v": n_v, "vt": n_vt, "vn": n_vn}[kind] for kind in kinds]
    if len(kinds) > 1:
        f_chunk = f_chunk.replace(b"//", b" ").replace(b"/", b" ")
    if not (_values_per_line(v_chunk, n_v, 3) and _values_per_line(f_chunk, n_f, 3 * len(per_corner))):
        return None
    vertices = _fromstring(v_chunk.translate(None, b"v"), np.float64)
    corners = _fromstring(f_chunk.translate(None, b"f"), np.int64)
    if vertices.size != 3 * n_v or corners.size != 3 * len(per_corner) * n_f:
        return None
    # Each index in range of its kind's lines (trimesh decides what other files mean).
    if len(per_corner) == 1:
        if corners.min() < 1 or corners.max() > n_v:
            return None
        faces = corners.reshape(n_f, 3) - 1
    else:
        corners = corners.reshape(n_f, 3, len(per_corner))
        for column, count in enumerate(per_corner):
            if corners[..., column].min() < 1 or corners[..., column].max() > count:
                return None
        faces = np.ascontiguousarray(corners[..., 0]) - 1
    vertices = vertices.reshape(n_v, 3)
    # As trimesh: keep only the vertices some face uses, in file order.
    used = np.zeros(n_v, dtype=bool)
    used[faces.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        faces = np.take(remap, faces)
        vertices = vertices[used]
    return vertices, faces


def _corner_form(f_chunk: bytes, n_faces: int) -> Optional[list[str]]:
    """The kinds of index every face corner holds, in order (``v``, ``v/vt``, ``v//vn`` or
    ``v/vt/vn``), or None where the corners do not all share one form. Counted, not split:
    every corner has the form's slashes exactly when the file's slash counts are these."""
    if b"/" not in f_chunk:  # a search that stops at the first: plain files count nothing
        return ["v"]
    slashes, doubles = f_chunk.count(b"/"), f_chunk.count(b"//")
    corners = 3 * n_faces
    if slashes == corners and doubles == 0:
        return ["v", "vt"]
    if slashes == 2 * corners and doubles == corners:
        return ["v", "vn"]
    if slashes == 2 * corners and doubles == 0:
        return ["v", "vt", "vn"]
    return None


def _fromstring(text: bytes, dtype) -> np.ndarray:
    """``np.fromstring`` (what trimesh uses); what it cannot read to the end gives an empty
    array, which the caller's count check turns into a fallback to trimesh."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return np.fromstring(text, sep=" ", dtype=dtype)
        except ValueError:  # numpy 2: "could not be read to its end due to unmatched data"
            return np.zeros(0, dtype=dtype)


def material_library(data: bytes) -> Optional[str]:
    """The material library a file :func:`read_plain_obj` reads names (its ``mtllib`` line),
    as written, or None; where it exists, the caller leaves the file to trimesh (colours)."""
    at = data.find(b"mtllib ")
    if at < 0:
        return None
    end = data.find(b"\n", at)
    return data[at + 7:end if end >= 0 else len(data)].decode("utf-8", "replace").strip()


def _v_lines(block: bytes, v: bool = True) -> bytes:
    """The ``v`` lines (else the ``vt`` and ``vn`` lines) of a block of ``v``, ``vt`` and
    ``vn`` lines (from the newline before the first to the one after the last) as one chunk
    of the same form: one numpy mask."""
    c = np.frombuffer(block, dtype=np.uint8)
    starts = np.flatnonzero(c == _NEWLINE)  # before each line, and the last byte
    is_v = c[starts[:-1] + 2] == _SPACE      # "\nv " against "\nvt" and "\nvn"
    return c[:-1][np.repeat(is_v == v, np.diff(starts))].tobytes() + b"\n"


def _comments(lines: bytes, materials: bool = False) -> bool:
    """Whether the lines of ``lines`` (which starts and ends with a newline) are all empty or
    comments, or with ``materials`` also ``mtllib`` and ``usemtl`` lines. Only the few lines
    of a header are split here."""
    if len(lines) <= 1:
        return True
    keep = (b"#", b"mtllib ", b"usemtl ") if materials else (b"#",)
    return all(not line or line.startswith(keep) for line in lines[1:-1].split(b"\n"))


def _values_per_line(chunk: bytes, n_lines: int, values: int) -> bool:
    """Whether each of the ``n_lines`` lines of ``chunk`` (each after a newline) is a keyword
    and ``values`` values, separated by single spaces."""
    if b"  " in chunk or b" \n" in chunk or b"\n " in chunk or b"\t" in chunk:
        return False
    c = np.frombuffer(chunk, dtype=np.uint8)
    spaces = np.flatnonzero(c == _SPACE)
    if len(spaces) != values * n_lines:
        return False
    newlines = np.flatnonzero(c == _NEWLINE)  # n_lines + 1: before each line and at the end
    per_line = spaces.reshape(n_lines, values)
    return bool(np.all(per_line[:, 0] > newlines[:-1]) and np.all(per_line[:, -1] < newlines[1:]))
