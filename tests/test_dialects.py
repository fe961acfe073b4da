"""The engine-facing GLSL library compiles unchanged as GLSL 3.30 core, 4.10, 4.50 and ES 3.00.

Each dialect has a wrapper (``shaders/tools/dialect_*.frag``) that states its ``#version``
(and, for ES, precision) and includes ``lib/ao_volume.glsl`` and ``lib/ao_distance.glsl`` as
an engine would. Desktop
dialects compile, link and run on the real GL context and must match the numpy mirror; ES
3.00 is compiled by glslang (Debian ``glslang-tools``), a real ES front end, and, where the
driver has ARB_ES3_compatibility (Mesa does), also run on the GL context. The WebGL2 sample's
own shaders are compiled as ES 3.00 too.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import moderngl
import numpy as np
import pytest

from aogpu import evaluate
from aogpu.gl.shaders import build_source

DESKTOP = ["330", "410", "450"]
GLSLANG = shutil.which("glslangValidator")


def probe_inputs(rng, n=256):
    w = rng.uniform(0, 1, n)
    w[:8] = [0, 1, 0.5, 1e-7, 0.999, 0.25, 0.75, 0.0]
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    dsa = np.concatenate([d * (w * rng.uniform(0, 1, n))[:, None], w[:, None]], axis=1)
    dsa[7, :3] = 0.0
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    uvw = rng.uniform(-0.1, 1.1, (n, 3))
    return dsa, normals, uvw


def run_probe(ctx, dialect, dsa, normals, uvw, volume, fragment: str = "dialect", vec3s: dict | None = None):
    """Draw the probe ``tools/{fragment}_{dialect}.frag`` over one row of pixels, one per
    input (dsa, normal, volume coordinate), with ``vec3s`` as extra uniforms; (n, 4) out."""
    gl = ctx.gl
    ctx.make_current()
    n = len(dsa)
    prog = ctx.program(f"tools/dialect_{dialect}.vert", f"tools/{fragment}_{dialect}.frag")
    rows = np.zeros((3, n, 4), np.float32)
    rows[0], rows[1, :, :3], rows[2, :, :3] = dsa, normals, uvw
    inputs = gl.texture((n, 3), 4, rows.tobytes(), dtype="f4")
    inputs.filter = (moderngl.NEAREST, moderngl.NEAREST)
    nz, ny, nx = volume.shape[:3]
    vol = gl.texture3d((nx, ny, nz), 4, np.ascontiguousarray(volume, np.float32).tobytes(), dtype="f4")
    vol.filter = (moderngl.LINEAR, moderngl.LINEAR)
    vol.repeat_x = vol.repeat_y = vol.repeat_z = False
    target = gl.texture((n, 1), 4, dtype="f4")
    fbo = gl.framebuffer([target])
    vao = gl.vertex_array(prog, [])
    try:
        inputs.use(0)
        vol.use(1)
        prog["u_inputs"].value = 0
        prog["u_volume"].value = 1
        for name, value in (vec3s or {}).items():
            prog[name].value = tuple(float(v) for v in value)
        fbo.use()
        gl.viewport = (0, 0, n, 1)
        vao.render(moderngl.TRIANGLES, vertices=3)
        return np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(n, 4)
    finally:
        ctx.unbind_framebuffer()  # a released framebuffer left bound breaks the next one made
        for r in (vao, fbo, target, vol, inputs):
            r.release()


def expected(dsa, normals, uvw, volume):
    directed = evaluate.directed_occlusion(dsa, normals)
    bounds = np.array([[0.0, 0, 0], [1, 1, 1]])
    local = evaluate.volume_occlusion(volume, bounds, uvw, normals)
    cap = evaluate.cap_form_factor(np.clip(normals[:, 0], -1, 1), np.clip(normals[:, 1], -1, 1))
    dist = evaluate.volume_distance(volume[..., 0], bounds, uvw, np.eye(4), 1.0 + np.abs(normals[:, 2]))
    return directed, local, cap, dist


@pytest.mark.parametrize("dialect", DESKTOP)
def test_desktop_dialect_compiles_and_matches_numpy(ctx, rng, dialect):
    dsa, normals, uvw = probe_inputs(rng)
    volume = np.concatenate([probe_inputs(rng, 4 * 5 * 6)[0]]).reshape(4, 5, 6, 4)
    out = run_probe(ctx, dialect, dsa, normals, uvw, volume)
    directed, local, cap, dist = expected(dsa, normals, uvw, volume)
    # The same 1e-5 the compute-shader test holds the library to (float32 on the GPU).
    np.testing.assert_allclose(out[:, 0], directed, atol=1e-5)
    np.testing.assert_allclose(out[:, 1], local, atol=1e-5)
    np.testing.assert_allclose(out[:, 2], cap, atol=1e-5)
    np.testing.assert_allclose(out[:, 3], dist, atol=1e-5)  # lib/ao_distance.glsl


def test_es300_runs_on_the_gl_context_where_supported(ctx, rng):
    if "GL_ARB_ES3_compatibility" not in ctx.gl.extensions:
        pytest.skip(f"{ctx.renderer} lacks GL_ARB_ES3_compatibility (glslang still checks ES 3.00 below)")
    dsa, normals, uvw = probe_inputs(rng)
    volume = probe_inputs(rng, 3 * 3 * 3)[0].reshape(3, 3, 3, 4)
    out = run_probe(ctx, "es300", dsa, normals, uvw, volume)
    directed, local, cap, dist = expected(dsa, normals, uvw, volume)
    np.testing.assert_allclose(out[:, 0], directed, atol=1e-5)
    np.testing.assert_allclose(out[:, 1], local, atol=1e-5)
    np.testing.assert_allclose(out[:, 3], dist, atol=1e-5)


ES_SOURCES = [("tools/dialect_es300.vert", "vert"), ("tools/dialect_es300.frag", "frag"),
              ("webgl/scene.vert", "vert"), ("webgl/scene.frag", "frag")]


@pytest.mark.parametrize("name,stage", ES_SOURCES)
def test_es300_compiles_with_glslang(tmp_path, name, stage):
    if GLSLANG is None:
        message = "glslangValidator not found: apt-get install glslang-tools (.ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)  # CI must check the ES dialect, never skip it
        pytest.skip(message)
    source = build_source(name)
    assert source.lstrip().startswith("#version 300 es")
    if stage == "frag":
        assert "AOGPU_AO_VOLUME_GLSL" in source  # the library really is in there
        if name.startswith("tools/"):
            assert "AOGPU_AO_DISTANCE_GLSL" in source
    path = tmp_path / f"shader.{stage}"
    path.write_text(source)
    r = subprocess.run([GLSLANG, "-S", stage, str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_glslang_rejects_a_broken_es_shader(tmp_path):
    """The ES check can fail: desktop-only syntax in an ES 3.00 shader is an error."""
    if GLSLANG is None:
        pytest.skip("glslangValidator not found")
    path = tmp_path / "bad.frag"
    # No float precision in an ES fragment shader, and a desktop-only `double`.
    path.write_text("#version 300 es\nout vec4 c;\nvoid main() { double d = 1.0; c = vec4(d); }\n")
    r = subprocess.run([GLSLANG, "-S", "frag", str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
