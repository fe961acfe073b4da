"""Finding GLSL sources and resolving ``#include`` -- no GL needed, so it is tested on its own.

Sources live in the top-level ``shaders/`` folder of a checkout and in the ``aogpu.shaders``
package of an installed wheel. Include names are paths relative to that root, e.g.
``#include "lib/ao_volume.glsl"``, resolved recursively; a cycle is an error that shows the
chain. Defines are injected right after the ``#version`` line.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Callable, Mapping, Optional

from ..errors import ShaderError

_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]+[<"]([^>"]+)[>"][ \t]*(?://.*)?$')
_VERSION = re.compile(r"^[ \t]*#[ \t]*version\b.*$", re.MULTILINE)
_MARKER = "lib/ao_volume.glsl"  # a file only our shader tree has


@lru_cache(maxsize=1)
def shader_root() -> Path:
    """The folder holding the GLSL tree: the checkout's ``shaders/`` if present, else the wheel's."""
    checkout = Path(__file__).resolve().parents[2] / "shaders"
    if (checkout / _MARKER).is_file():
        return checkout
    for packaged in _packaged_roots():
        if (packaged / _MARKER).is_file():
            return packaged
    raise ShaderError(
        "cannot find aogpu's GLSL sources (shaders/); reinstall aogpu or run from a full checkout"
    )


def _packaged_roots() -> list[Path]:
    # Imported here: importlib.resources costs ~10 ms at start-up (it pulls in inspect and
    # tempfile), and only an installed wheel, not a checkout, needs it.
    import importlib.util
    from importlib import resources

    # `aogpu.shaders` is a namespace package (the tree holds no Python), so ask for its
    # search locations rather than a single resources path.
    try:
        spec = importlib.util.find_spec("aogpu.shaders")
    except ModuleNotFoundError:
        return []
    if spec is None:
        return []
    roots = [Path(p) for p in (spec.submodule_search_locations or [])]
    try:
        roots.append(Path(str(resources.files("aogpu.shaders"))))
    except (ModuleNotFoundError, TypeError):
        pass
    return roots


def read_source(name: str, root: Optional[Path] = None) -> str:
    """Read one GLSL file by its name relative to the shader root."""
    base = root if root is not None else shader_root()
    path = (base / name).resolve()
    if base.resolve() not in path.parents:
        raise ShaderError(f"shader name {name!r} points outside the shader tree")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ShaderError(f"shader source not found: {name} (looked in {base})") from None


def resolve_includes(
    name: str,
    reader: Optional[Callable[[str], str]] = None,
    _stack: tuple[str, ...] = (),
    _done: Optional[set] = None,
) -> str:
    """Return ``name``'s source with every ``#include`` replaced by its file, recursively.

    Each file is included once per program (a later include of the same file is dropped, like
    ``#pragma once``), and a cycle raises :class:`ShaderError` naming the chain.
    """
    read = reader if reader is not None else read_source
    done = _done if _done is not None else set()
    if name in _stack:
        chain = " -> ".join(_stack + (name,))
        raise ShaderError(f"#include cycle: {chain}")
    done.add(name)
    out = []
    for lineno, line in enumerate(read(name).splitlines(), start=1):
        m = _INCLUDE.match(line)
        if not m:
            if line.lstrip().startswith("#include"):
                raise ShaderError(f"{name}:{lineno}: malformed #include: {line.strip()!r}")
            out.append(line)
            continue
        target = m.group(1)
        if target in _stack or target == name:
            chain = " -> ".join(_stack + (name, target))
            raise ShaderError(f"#include cycle: {chain}")
        if target in done:
            continue
        try:
            out.append(resolve_includes(target, read, _stack + (name,), done))
        except ShaderError as exc:
            if "cycle" in str(exc) or "included from" in str(exc):
                raise
            raise ShaderError(f"{exc} (included from {name}:{lineno})") from None
    return "\n".join(out)


def with_defines(source: str, defines: Mapping[str, object]) -> str:
    """Insert ``#define NAME VALUE`` lines after the ``#version`` line (or at the top)."""
    if not defines:
        return source
    lines = []
    for key, value in defines.items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ShaderError(f"invalid #define name {key!r}")
        if isinstance(value, bool):
            value = int(value)
        lines.append(f"#define {key} {value}" if value is not None and value != "" else f"#define {key}")
    block = "\n".join(lines)
    m = _VERSION.search(source)
    if m is None:
        return block + "\n" + source
    return source[: m.end()] + "\n" + block + source[m.end():]


def build_source(name: str, defines: Optional[Mapping[str, object]] = None,
                 reader: Optional[Callable[[str], str]] = None) -> str:
    """The full text of one shader stage: includes resolved, defines injected."""
    return with_defines(resolve_includes(name, reader), defines or {})
