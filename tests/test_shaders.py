"""The GLSL loader: include resolution, cycles, defines -- no GPU needed."""

from __future__ import annotations

import re

import pytest

from aogpu.errors import ShaderError
from aogpu.gl.shaders import build_source, read_source, resolve_includes, shader_root, with_defines


def reader_of(files: dict[str, str]):
    def read(name: str) -> str:
        if name not in files:
            raise ShaderError(f"shader source not found: {name}")
        return files[name]
    return read


def test_nested_includes_resolve_in_order_and_once():
    files = {
        "main.comp": '#version 430\n#include "a.glsl"\n#include "b.glsl"\nvoid main() {}',
        "a.glsl": '#include "common.glsl"\nfloat a() { return c(); }',
        "b.glsl": '#include "common.glsl"\nfloat b() { return c(); }',
        "common.glsl": "float c() { return 1.0; }",
    }
    src = resolve_includes("main.comp", reader_of(files))
    assert src.count("float c()") == 1
    assert src.index("float c()") < src.index("float a()") < src.index("float b()") < src.index("void main")
    assert "#include" not in src


def test_include_cycle_is_reported_with_its_chain():
    files = {"x.glsl": '#include "y.glsl"', "y.glsl": '#include "z.glsl"', "z.glsl": '#include "x.glsl"'}
    with pytest.raises(ShaderError, match=r"cycle: x\.glsl -> y\.glsl -> z\.glsl -> x\.glsl"):
        resolve_includes("x.glsl", reader_of(files))


def test_self_include_is_a_cycle():
    with pytest.raises(ShaderError, match="cycle"):
        resolve_includes("s.glsl", reader_of({"s.glsl": '#include "s.glsl"'}))


def test_missing_include_names_the_including_file():
    files = {"m.glsl": 'void f();\n#include "nope.glsl"'}
    with pytest.raises(ShaderError, match=r"nope\.glsl.*included from m\.glsl:2"):
        resolve_includes("m.glsl", reader_of(files))


def test_malformed_include_is_an_error():
    with pytest.raises(ShaderError, match="malformed"):
        resolve_includes("m.glsl", reader_of({"m.glsl": "#include nope.glsl"}))


def test_angle_bracket_includes_and_trailing_comments():
    files = {"m.glsl": "#include <lib.glsl>  // the lib", "lib.glsl": "float lib();"}
    assert resolve_includes("m.glsl", reader_of(files)).strip() == "float lib();"


def test_defines_go_right_after_version():
    src = with_defines("#version 430\nvoid main() {}", {"A": 1, "B": True, "C": "x * 2"})
    lines = src.splitlines()
    assert lines[0] == "#version 430"
    assert lines[1:4] == ["#define A 1", "#define B 1", "#define C x * 2"]
    assert lines[4] == "void main() {}"


def test_defines_without_version_go_first_and_names_are_checked():
    assert with_defines("void f();", {"X": 3}).startswith("#define X 3\n")
    with pytest.raises(ShaderError, match="invalid #define"):
        with_defines("void f();", {"bad name": 1})


def test_names_cannot_escape_the_shader_tree(tmp_path):
    (tmp_path / "inside.glsl").write_text("x")
    with pytest.raises(ShaderError, match="outside"):
        read_source("../secret.glsl", root=tmp_path)


def test_every_shipped_shader_resolves():
    root = shader_root()
    files = sorted(p for p in root.rglob("*") if p.suffix in {".glsl", ".comp", ".vert", ".frag", ".geom"})
    assert len(files) >= 8
    for path in files:
        src = build_source(path.relative_to(root).as_posix())
        assert "#include" not in src
        if path.suffix != ".glsl":  # stage files carry their own #version
            assert re.match(r"\s*#version \d+", src), path


def test_engine_library_needs_no_include_resolver():
    # Engines include shaders/lib/ao_volume.glsl as-is, so it must be self-contained.
    text = (shader_root() / "lib" / "ao_volume.glsl").read_text()
    assert not re.search(r"^\s*#\s*include", text, re.MULTILINE)
    assert not re.search(r"^\s*#\s*version", text, re.MULTILINE)
