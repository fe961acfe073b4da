"""The engine-facing GLSL library (shaders/lib/ao_volume.glsl) and its numpy mirror."""

from __future__ import annotations

import re

import numpy as np
import pytest

from aogpu import evaluate
from aogpu.gl.shaders import read_source, shader_root
from aogpu.gpu_evaluate import (cap_form_factor_gpu, directed_occlusion_gpu, object_normals_gpu,
                                volume_occlusion_gpu, volume_occlusion_world_gpu)
from aogpu.render.transforms import rotation, scaling, translation

TOL = 1e-5


def random_dsa(rng: np.random.Generator, n: int) -> np.ndarray:
    """Valid directed solid angles (n, 4): W in [0, 1], |xyz| <= W, with some exact zeros."""
    w = rng.uniform(0, 1, n) ** 2
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    out = np.concatenate([d * (w * rng.uniform(0, 1, n))[:, None], w[:, None]], axis=1)
    out[: n // 20] = 0.0                       # empty cells
    out[n // 20: n // 10, :3] = 0.0            # no direction at all
    return out


def random_volume(rng: np.random.Generator, shape=(7, 5, 9)) -> np.ndarray:
    nz, ny, nx = shape
    return random_dsa(rng, nz * ny * nx).reshape(nz, ny, nx, 4).astype(np.float32)


def random_similarity(rng: np.random.Generator) -> np.ndarray:
    return (translation(rng.uniform(-5, 5, 3)) @ rotation(rng.normal(size=3), rng.uniform(0, 360))
            @ scaling(rng.uniform(0.2, 5.0)))


def random_normals(rng: np.random.Generator, n: int) -> np.ndarray:
    normals = rng.normal(size=(n, 3)) * rng.uniform(0.1, 3.0, (n, 1))   # not unit on purpose
    normals[:5] = 0.0                                                   # zero normals are legal
    return normals


BOUNDS = np.array([[-1.0, 0.5, -2.0], [2.0, 1.5, 4.0]])  # strongly non-cubic cells


# -- numpy: the normal transform -----------------------------------------------------------
def test_object_normal_derivation_matches_inverse_rotation(rng):
    for _ in range(20):
        model = random_similarity(rng)
        rot = model[:3, :3] / np.cbrt(np.linalg.det(model[:3, :3]))
        w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
        n_obj = rng.normal(size=(50, 3))
        n_world = n_obj @ rot.T
        got = evaluate.object_normals(w2v, n_world)
        got /= np.linalg.norm(got, axis=1, keepdims=True)
        want = n_obj / np.linalg.norm(n_obj, axis=1, keepdims=True)
        np.testing.assert_allclose(got, want, atol=1e-12)
        # The naive mat3(worldToVolume) * n is wrong for non-cubic cells: the test can fail.
        naive = n_world @ w2v[:3, :3].T
        naive /= np.linalg.norm(naive, axis=1, keepdims=True)
        assert np.abs(naive - want).max() > 0.1


def test_world_entry_is_invariant_under_moving_the_object(rng):
    data = random_volume(rng)
    p_obj = rng.uniform(BOUNDS[0] - 0.3, BOUNDS[1] + 0.3, (400, 3))
    n_obj = random_normals(rng, 400)
    local = evaluate.volume_occlusion(data, BOUNDS, p_obj, n_obj)
    assert (local > 0).sum() > 100
    for _ in range(5):
        model = random_similarity(rng)
        rot = model[:3, :3] / np.cbrt(np.linalg.det(model[:3, :3]))
        w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
        p_world = p_obj @ model[:3, :3].T + model[:3, 3]
        world = evaluate.volume_occlusion_world(data, w2v, p_world, n_obj @ rot.T)
        np.testing.assert_allclose(world, local, atol=1e-9)


def test_border_fade_is_continuous_and_zero_outside(rng):
    data = np.zeros((12, 12, 12, 4), np.float32)
    data[..., 3] = 0.5                          # uniform occlusion everywhere, no direction
    # March from the centre out through the +x face: the term falls smoothly to 0.
    x = np.linspace(0.5, 1.2, 701)
    uvw = np.stack([x, np.full_like(x, 0.5), np.full_like(x, 0.5)], axis=1)
    occ = evaluate.volume_occlusion_local(data, uvw, np.tile([0, 1, 0], (len(x), 1)))
    width = evaluate.DEFAULT_BORDER_FADE_TEXELS / 12
    assert np.all(occ[x > 1.0] == 0.0)
    np.testing.assert_allclose(occ[x <= 1.0 - width], 0.5, atol=1e-12)
    assert np.abs(np.diff(occ)).max() < 0.01  # no seam: steps of 0.001 uvw change it little
    assert occ[np.searchsorted(x, 1.0)] == 0.0


def test_fast_form_factor_error_is_as_documented():
    c, k = np.meshgrid(np.linspace(-1, 1, 801), np.linspace(-1, 1, 801))
    exact = evaluate.cap_form_factor(c.ravel(), k.ravel(), "exact")
    fast = evaluate.cap_form_factor(c.ravel(), k.ravel(), "fast")
    err = np.abs(fast - exact)
    assert err.max() <= 0.0137, err.max()     # the figure the GLSL comment and README quote
    assert err.max() > 0.005                  # and it is an approximation, not the same thing
    assert fast.min() >= 0.0 and fast.max() <= 1.0
    # Continuous across the hemisphere (cos_alpha = 0), where small and large caps meet.
    c1 = np.linspace(-1, 1, 201)
    below = evaluate.cap_form_factor(c1, np.full_like(c1, 1e-7), "fast")
    above = evaluate.cap_form_factor(c1, np.full_like(c1, -1e-7), "fast")
    assert np.abs(below - above).max() < 1e-5


def test_normal_offset_reads_outside_the_surface_cell():
    # One occupied layer at z cell 4 whose occluders lie toward -z (below); a receiver on its
    # top face with normal +z reads the layer itself at offset 0 but the open cell above at 1.
    data = np.zeros((10, 10, 10, 4), np.float32)
    data[4, ..., 3] = 0.6
    data[4, ..., 2] = -0.0                      # no direction: uniform occlusion 0.6
    uvw = np.array([[0.5, 0.5, 0.45]])          # centre of cell 4 on z
    up = np.array([[0.0, 0.0, 1.0]])
    at_point = evaluate.volume_occlusion_local(data, uvw, up, normal_offset_texels=0.0)
    offset = evaluate.volume_occlusion_local(data, uvw, up, normal_offset_texels=1.0)
    np.testing.assert_allclose(at_point, 0.6, atol=1e-12)
    np.testing.assert_allclose(offset, 0.0, atol=1e-12)
    # A zero normal does not move the read (and gets the uniform occlusion).
    np.testing.assert_allclose(evaluate.volume_occlusion_local(data, uvw, 0 * up), 0.6, atol=1e-12)


def test_unknown_form_factor_is_rejected():
    with pytest.raises(ValueError, match="form_factor"):
        evaluate.cap_form_factor(0.0, 0.5, "cheap")


# -- the GLSL source itself ------------------------------------------------------------------
def test_library_is_self_contained():
    source = read_source("lib/ao_volume.glsl")
    assert not re.search(r"^\s*#\s*include", source, re.MULTILINE)
    assert "float aoVolumeOcclusion(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal)" in source


@pytest.mark.parametrize("version", ["330 core", "300 es"])
@pytest.mark.parametrize("form_factor", [0, 1])
def test_library_compiles_as_portable_glsl(ctx, version, form_factor):
    # Mesa's core contexts accept GLSL 3.30 and ES 3.00 shaders: the library must need nothing
    # newer (no 4.x built-ins, no implicit int/float conversions ES rejects).
    es = version.endswith("es")
    head = f"#version {version}\n#define AO_FORM_FACTOR {form_factor}\n"
    if es:
        head += "precision highp float;\nprecision highp sampler3D;\n"
    lib = read_source("lib/ao_volume.glsl")
    vert = head + "in vec3 p;\nvoid main() { gl_Position = vec4(p, 1.0); }\n"
    frag = (head + lib + "\nuniform sampler3D v;\nuniform mat4 m;\nin vec3 q;\nout vec4 color;\n"
            "void main() { color = vec4(aoVolumeOcclusion(v, m, q, vec3(0.0, 1.0, 0.0))); }\n")
    vert = vert.replace("in vec3 p;", "in vec3 p;\nout vec3 q;").replace(
        "gl_Position = vec4(p, 1.0);", "q = p; gl_Position = vec4(p, 1.0);")
    prog = ctx.gl.program(vertex_shader=vert, fragment_shader=frag)
    prog.release()


# -- GPU against numpy -----------------------------------------------------------------------
@pytest.mark.parametrize("form_factor", ["exact", "fast"])
def test_cap_form_factor_gpu_matches_numpy(ctx, rng, form_factor):
    c = rng.uniform(-1, 1, 20000)
    k = rng.uniform(-1, 1, 20000)
    got = cap_form_factor_gpu(ctx, c, k, form_factor)
    want = evaluate.cap_form_factor(c.astype(np.float32), k.astype(np.float32), form_factor)
    np.testing.assert_allclose(got, want, atol=TOL)


@pytest.mark.parametrize("form_factor", ["exact", "fast"])
def test_directed_occlusion_gpu_matches_numpy(ctx, rng, form_factor):
    dsa = random_dsa(rng, 20000).astype(np.float32)
    normals = random_normals(rng, 20000).astype(np.float32)
    got = directed_occlusion_gpu(ctx, dsa, normals, form_factor)
    want = evaluate.directed_occlusion(dsa, normals, form_factor)
    np.testing.assert_allclose(got, want, atol=TOL)
    assert got.min() >= 0.0 and got.max() <= 1.0


def test_object_normals_gpu_matches_numpy(ctx, rng):
    for _ in range(3):
        w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(random_similarity(rng))
        n = random_normals(rng, 500)
        got = object_normals_gpu(ctx, w2v, n)
        want = evaluate.object_normals(w2v.astype(np.float32), n.astype(np.float32))
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    # A degenerate matrix (a zero row) must not produce NaN.
    degenerate = np.eye(4)
    degenerate[1, :3] = 0.0
    got = object_normals_gpu(ctx, degenerate, np.ones((4, 3)))
    assert np.all(np.isfinite(got)) and np.all(got[:, 1] == 0.0)


@pytest.mark.parametrize("form_factor", ["exact", "fast"])
def test_local_entry_gpu_matches_numpy(ctx, rng, form_factor):
    data = random_volume(rng)
    points = rng.uniform(BOUNDS[0] - 0.2, BOUNDS[1] + 0.2, (20000, 3))
    normals = random_normals(rng, 20000)
    got = volume_occlusion_gpu(ctx, data, BOUNDS, points, normals, form_factor)
    uvw = ((points - BOUNDS[0]) / (BOUNDS[1] - BOUNDS[0])).astype(np.float32)
    want = evaluate.volume_occlusion_local(data, uvw, normals.astype(np.float32), form_factor)
    np.testing.assert_allclose(got, want, atol=TOL)


@pytest.mark.parametrize("form_factor", ["exact", "fast"])
@pytest.mark.parametrize("fade,offset", [(None, None), (0.0, 0.0), (0.75, 2.5)])
def test_world_entry_gpu_matches_numpy(ctx, rng, form_factor, fade, offset):
    data = random_volume(rng)
    model = random_similarity(rng)
    w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
    p_obj = rng.uniform(BOUNDS[0] - 0.3, BOUNDS[1] + 0.3, (20000, 3))
    points = p_obj @ model[:3, :3].T + model[:3, 3]
    normals = random_normals(rng, 20000)
    got = volume_occlusion_world_gpu(ctx, data, w2v, points, normals, form_factor, fade, offset)
    width = evaluate.DEFAULT_BORDER_FADE_TEXELS if fade is None else fade
    step = evaluate.DEFAULT_NORMAL_OFFSET_TEXELS if offset is None else offset
    # Compare against the mirror fed the same float32 inputs the GPU saw.
    want = evaluate.volume_occlusion_world(data, w2v.astype(np.float32), points.astype(np.float32),
                                           normals.astype(np.float32), form_factor, width, step)
    inside = np.all((p_obj >= BOUNDS[0]) & (p_obj <= BOUNDS[1]), axis=1)
    assert inside.sum() > 5000 and (~inside).sum() > 2000
    # Points near a face can land on either side of it in float32: skip the thin shell where
    # the two disagree about inside/outside, and require exact zeros clearly outside.
    uvw = evaluate.uvw_matrix(BOUNDS)[:3, :3] @ (p_obj - BOUNDS[0]).T
    margin = np.minimum(uvw.T, 1 - uvw.T).min(axis=1)
    clear = np.abs(margin) > 1e-5
    np.testing.assert_allclose(got[clear], want[clear], atol=TOL)
    assert np.all(got[margin < -1e-5] == 0.0)
    assert got.min() >= 0.0 and got.max() <= 1.0


def test_readme_snippet_compiles(ctx):
    # The README's engine example must stay valid GLSL against the library.
    readme = (shader_root().parent / "README.md").read_text()
    block = re.search(r"```glsl\n(#version 330 core\n.*?)```", readme, re.DOTALL)
    assert block, "README lost its GLSL 3.30 example"
    frag = block.group(1).replace('#include "lib/ao_volume.glsl"', read_source("lib/ao_volume.glsl"))
    vert = ("#version 330 core\nin vec3 p;\nout vec3 v_worldPos;\nout vec3 v_worldNormal;\n"
            "void main() { v_worldPos = p; v_worldNormal = p; gl_Position = vec4(p, 1.0); }\n")
    ctx.gl.program(vertex_shader=vert, fragment_shader=frag).release()
