"""A fast reader for plain Wavefront OBJ files, so ``aogpu bake mesh.obj`` need not import trimesh.

Importing trimesh costs about 0.15 s and its OBJ parser about 0.3 s on the 69k-face bunny;
this reader takes about 30 ms. It accepts only files whose every line is ``v X Y Z``,
``f I J K`` (three positive 1-based indices, no ``/``), a ``#`` comment or empty, and returns
exactly what ``trimesh.load(path, process=False)`` gives for them (same float parser, same
dropping of vertices no face uses; a test compares the two). Anything else -- normals,
texture coordinates, quads, groups, materials, negative indices -- returns ``None`` and the
caller falls back to trimesh.
"""

from __future__ import annotations

import warnings
from typing import Optional

import numpy as np

_NEWLINE, _SPACE = 10, 32


def read_plain_obj(data: bytes) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """``(vertices (V, 3) float64, faces (F, 3) int64)`` of a plain OBJ, else ``None``.

    Plain here also means laid out as such files are written: every ``v`` line, then every
    ``f`` line, values separated by single spaces; comments and empty lines only before,
    between and after the two blocks.
    Every check is a byte-string scan or one numpy pass; nothing loops over lines in Python.
    """
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
        if b"\r" in data:
            return None
    if b"\\\n" in data or b"-e" in data or b"+e" in data:  # trimesh rewrites these first
        return None
    if b"usemtl" in data or b"mtllib" in data:  # even in a comment, trimesh acts on these
        return None
    text = b"\n" + data.strip() + b"\n"
    n_v, n_f = text.count(b"\nv "), text.count(b"\nf ")
    if n_v < 3 or n_f == 0:
        return None
    first_v, first_f = text.find(b"\nv "), text.find(b"\nf ")  # the newline before each
    end_v = text.find(b"\n", text.rfind(b"\nv ") + 1)  # the newline after the last v line
    end_f = text.find(b"\n", text.rfind(b"\nf ") + 1)
    if first_f < end_v:
        return None
    v_chunk, f_chunk = text[first_v:end_v + 1], text[first_f:end_f + 1]
    # Only v lines in the v chunk, only f lines in the f chunk, only comments or empty lines
    # before and between them.
    if v_chunk.count(b"\n") - 1 != n_v or f_chunk.count(b"\n") - 1 != n_f:
        return None
    if not (_comments(text[:first_v + 1]) and _comments(text[end_v:first_f + 1]) and _comments(text[end_f:])):
        return None
    # Only the bytes of decimal numbers (and the keyword) appear in the data lines.
    if v_chunk.translate(None, b"0123456789.-+eE v\n") or f_chunk.translate(None, b"0123456789 f\n"):
        return None
    if not (_three_per_line(v_chunk, n_v) and _three_per_line(f_chunk, n_f)):
        return None
    vertices = _fromstring(v_chunk.translate(None, b"v"), np.float64)
    faces = _fromstring(f_chunk.translate(None, b"f"), np.int64)
    if vertices.size != 3 * n_v or faces.size != 3 * n_f:
        return None
    if faces.min() < 1 or faces.max() > n_v:
        return None  # trimesh decides what such a file means
    vertices = vertices.reshape(n_v, 3)
    faces = faces.reshape(n_f, 3) - 1
    # As trimesh: keep only the vertices some face uses, in file order.
    used = np.zeros(n_v, dtype=bool)
    used[faces.ravel()] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        faces = np.take(remap, faces)
        vertices = vertices[used]
    return vertices, faces


def _fromstring(text: bytes, dtype) -> np.ndarray:
    """``np.fromstring`` (what trimesh uses); what it cannot read to the end gives an empty
    array, which the caller's count check turns into a fallback to trimesh."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return np.fromstring(text, sep=" ", dtype=dtype)
        except ValueError:  # numpy 2: "could not be read to its end due to unmatched data"
            return np.zeros(0, dtype=dtype)


def _comments(lines: bytes) -> bool:
    """Whether the lines of ``lines`` (which starts and ends with a newline) are all empty or
    comments. Only the few lines of a header are split here."""
    if len(lines) <= 1:
        return True
    return all(not line or line.startswith(b"#") for line in lines[1:-1].split(b"\n"))


def _three_per_line(chunk: bytes, n_lines: int) -> bool:
    """Whether each of the ``n_lines`` lines of ``chunk`` (each after a newline) is a keyword
    and three values, separated by single spaces."""
    if b"  " in chunk or b" \n" in chunk or b"\n " in chunk or b"\t" in chunk:
        return False
    c = np.frombuffer(chunk, dtype=np.uint8)
    spaces = np.flatnonzero(c == _SPACE)
    if len(spaces) != 3 * n_lines:
        return False
    newlines = np.flatnonzero(c == _NEWLINE)  # n_lines + 1: before each line and at the end
    per_line = spaces.reshape(n_lines, 3)
    return bool(np.all(per_line[:, 0] > newlines[:-1]) and np.all(per_line[:, 2] < newlines[1:]))
