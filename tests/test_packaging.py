"""An installed wheel ships the GLSL tree and finds it through importlib.resources."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest

from conftest import REPO


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(out), str(REPO)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (path,) = out.glob("aogpu-*.whl")
    return path


def test_wheel_contains_every_shader(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shaders = sorted(p.relative_to(REPO / "shaders").as_posix() for p in (REPO / "shaders").rglob("*")
                     if p.is_file())
    assert shaders
    missing = [s for s in shaders if f"aogpu/shaders/{s}" not in names]
    assert not missing, f"not in the wheel: {missing}"


def test_installed_wheel_resolves_shaders_without_the_checkout(wheel, tmp_path):
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
                        str(wheel)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    code = ("from aogpu.gl.shaders import shader_root, build_source; r = shader_root(); "
            "print(r); assert 'AOGPU_AO_VOLUME_GLSL' in build_source('tools/evaluate_points.comp')")
    env = dict(os.environ, PYTHONPATH=str(target))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().startswith(str(target)), r.stdout
