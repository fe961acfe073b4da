"""The first bounce (shaders/lib/ao_bounce.glsl): its lobes against numeric integrals, its
numpy mirror against the GLSL in every dialect, and its world entry point."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from aogpu import evaluate
from aogpu.gl.shaders import build_source, read_source
from aogpu.gpu_evaluate import (directed_bounce_lobes_gpu, volume_bounce_gpu, volume_bounce_occlusion_world_gpu,
                                volume_bounce_world_gpu)
from test_ao_library import BOUNDS, random_dsa, random_normals, random_similarity, random_volume
from test_dialects import run_probe

TOL = 1e-5
GLSLANG = shutil.which("glslangValidator")
LIGHT = np.array([0.45, 0.8, 0.4]) / np.linalg.norm([0.45, 0.8, 0.4])
UP = np.array([0.0, 1.0, 0.0])
COLOURS = dict(albedo=(0.8, 0.3, 0.1), light_color=(0.62, 0.58, 0.52), sky_color=(0.5, 0.53, 0.58))


def _sphere_directions(n: int, rng) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# -- the lobes are what the derivation says ------------------------------------------------
def test_sphere_lobe_is_the_mean_over_the_visible_half_of_a_sphere(rng):
    # f(v.l) = (1/pi) integral max(0, m.v) max(0, m.l) dm, estimated over 400k uniform normals.
    m = _sphere_directions(400_000, rng)
    v = np.array([0.0, 0.0, 1.0])
    for angle in (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0):
        a = np.radians(angle)
        light = np.array([np.sin(a), 0.0, np.cos(a)])
        weight = np.maximum(m @ v, 0.0)                       # projected area toward the receiver
        numeric = 4.0 * np.mean(weight * np.maximum(m @ light, 0.0))   # 4 pi / pi
        assert evaluate.bounce_sun_lobe(np.cos(a)) == pytest.approx(numeric, abs=4e-3)
        sky = 4.0 * np.mean(weight * (1.0 + m @ light) / 2.0)          # light standing in for up
        assert evaluate.bounce_sky_lobe(np.cos(a)) == pytest.approx(sky, abs=4e-3)
    # The flat-face lobe is the plain clamped cosine, and the two differ (the test can fail).
    c = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(evaluate.bounce_sun_lobe(c, "clamped"), np.maximum(c, 0.0))
    assert np.abs(evaluate.bounce_sun_lobe(c, "sphere") - evaluate.bounce_sun_lobe(c, "clamped")).max() > 0.3


@pytest.mark.parametrize("lobe", evaluate.BOUNCE_LOBES)
def test_lobe_means_over_all_directions_are_the_blend_targets(rng, lobe):
    # Undirected texels (directionality 0) use 1/4 and 1/2: the means of f and g over every v.
    c = _sphere_directions(400_000, rng) @ LIGHT
    assert np.mean(evaluate.bounce_sun_lobe(c, lobe)) == pytest.approx(0.25, abs=2e-3)
    assert np.mean(evaluate.bounce_sky_lobe(c, lobe)) == pytest.approx(0.5, abs=2e-3)
    dsa = np.array([[0.0, 0.0, 0.0, 0.5], [0.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(evaluate.directed_bounce_lobes(dsa, LIGHT, UP, lobe), [[0.25, 0.5]] * 2)


def test_bounce_is_occlusion_times_albedo_times_light():
    # A fully directed texel whose occluders lie straight up (D = +y): the side facing the
    # receiver looks down, so a light overhead reaches none of it with the flat-face lobe.
    data = np.zeros((8, 8, 8, 4), np.float32)
    data[..., 1], data[..., 3] = 0.4, 0.4
    uvw = np.array([[0.5, 0.5, 0.5]])
    n = np.array([[0.0, 1.0, 0.0]])
    occ = evaluate.volume_occlusion_local(data, uvw, n)[0]
    for lobe in evaluate.BOUNCE_LOBES:
        got = evaluate.volume_bounce_local(data, uvw, n, UP, UP, 0.5, 2.0, 1.0, lobe=lobe)[0]
        f = evaluate.bounce_sun_lobe(-1.0, lobe)
        g = evaluate.bounce_sky_lobe(-1.0, lobe)
        np.testing.assert_allclose(got, 0.5 * occ * (2.0 * f + 1.0 * g * (1.0 - occ)), atol=1e-12)
    lit_below = evaluate.volume_bounce_local(data, uvw, n, -UP, UP, 0.5, 2.0, 0.0, lobe="clamped")[0]
    np.testing.assert_allclose(lit_below, 0.5 * occ * 2.0, atol=1e-12)
    # Outside the volume: nothing.
    assert np.all(evaluate.volume_bounce_local(data, np.array([[1.2, 0.5, 0.5]]), n, UP, UP, 1, 1, 1) == 0)


def test_unknown_lobe_is_rejected():
    with pytest.raises(ValueError, match="bounce lobe"):
        evaluate.bounce_sun_lobe(0.5, "cosine")


def test_world_entry_is_invariant_under_moving_the_object(rng):
    data = random_volume(rng)
    p_obj = rng.uniform(BOUNDS[0] - 0.3, BOUNDS[1] + 0.3, (400, 3))
    n_obj = random_normals(rng, 400)
    l_obj, up_obj = _sphere_directions(2, rng)
    local = evaluate.volume_bounce(data, BOUNDS, p_obj, n_obj, l_obj, up_obj, **COLOURS)
    assert (local[:, 0] > 0).sum() > 100
    for _ in range(4):
        model = random_similarity(rng)
        rot = model[:3, :3] / np.cbrt(np.linalg.det(model[:3, :3]))
        w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
        p_world = p_obj @ model[:3, :3].T + model[:3, 3]
        world = evaluate.volume_bounce_world(data, w2v, p_world, n_obj @ rot.T, rot @ l_obj, rot @ up_obj, **COLOURS)
        np.testing.assert_allclose(world, local, atol=1e-9)


# -- GPU against numpy -----------------------------------------------------------------------
@pytest.mark.parametrize("lobe", evaluate.BOUNCE_LOBES)
def test_lobes_gpu_match_numpy(ctx, rng, lobe):
    dsa = random_dsa(rng, 20000).astype(np.float32)
    light, up = _sphere_directions(2, rng) * [[1.0], [2.5]]      # up not unit on purpose
    got = directed_bounce_lobes_gpu(ctx, dsa, light, up, lobe)
    want = evaluate.directed_bounce_lobes(dsa, light.astype(np.float32), up.astype(np.float32), lobe)
    np.testing.assert_allclose(got, want, atol=TOL)


@pytest.mark.parametrize("lobe", evaluate.BOUNCE_LOBES)
@pytest.mark.parametrize("form_factor", ["exact", "fast"])
def test_local_bounce_gpu_matches_numpy(ctx, rng, lobe, form_factor):
    data = random_volume(rng)
    points = rng.uniform(BOUNDS[0] - 0.2, BOUNDS[1] + 0.2, (20000, 3))
    normals = random_normals(rng, 20000)
    light, up = _sphere_directions(2, rng)
    got = volume_bounce_gpu(ctx, data, BOUNDS, points, normals, light, up, lobe=lobe, form_factor=form_factor,
                            **COLOURS)
    uvw = ((points - BOUNDS[0]) / (BOUNDS[1] - BOUNDS[0])).astype(np.float32)
    want = evaluate.volume_bounce_local(data, uvw, normals.astype(np.float32), light, up, lobe=lobe,
                                        form_factor=form_factor, **COLOURS)
    assert (want[:, 0] > 0).sum() > 5000
    np.testing.assert_allclose(got, want, atol=TOL)


def test_world_bounce_gpu_matches_numpy(ctx, rng):
    data = random_volume(rng)
    model = random_similarity(rng)
    w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
    p_obj = rng.uniform(BOUNDS[0] - 0.2, BOUNDS[1] + 0.2, (5000, 3))
    points = p_obj @ model[:3, :3].T + model[:3, 3]
    normals = random_normals(rng, 5000)
    got = volume_bounce_world_gpu(ctx, data, w2v, points, normals, LIGHT, UP, **COLOURS)
    want = evaluate.volume_bounce_world(data, w2v.astype(np.float32), points.astype(np.float32),
                                        normals.astype(np.float32), LIGHT, UP, **COLOURS)
    assert (want[:, 0] > 0).sum() > 1000
    np.testing.assert_allclose(got, want, atol=TOL)


def test_bounce_and_occlusion_in_one_read_match_both_terms(ctx, rng):
    data = random_volume(rng)
    model = random_similarity(rng)
    w2v = evaluate.uvw_matrix(BOUNDS) @ np.linalg.inv(model)
    points = rng.uniform(BOUNDS[0] - 0.2, BOUNDS[1] + 0.2, (5000, 3)) @ model[:3, :3].T + model[:3, 3]
    normals = random_normals(rng, 5000)
    both = evaluate.volume_bounce_occlusion_world(data, w2v, points, normals, LIGHT, UP, **COLOURS)
    np.testing.assert_array_equal(both[:, :3], evaluate.volume_bounce_world(data, w2v, points, normals, LIGHT, UP,
                                                                            **COLOURS))
    np.testing.assert_allclose(both[:, 3], evaluate.volume_occlusion_world(data, w2v, points, normals), atol=1e-12)
    got = volume_bounce_occlusion_world_gpu(ctx, data, w2v, points, normals, LIGHT, UP, **COLOURS)
    want = evaluate.volume_bounce_occlusion_world(data, w2v.astype(np.float32), points.astype(np.float32),
                                                  normals.astype(np.float32), LIGHT, UP, **COLOURS)
    assert (want[:, 3] > 0).sum() > 1000
    np.testing.assert_allclose(got, want, atol=TOL)


# -- every dialect -----------------------------------------------------------------------------
def _run_dialect(ctx, dialect, dsa, normals, uvw, volume):
    vec3s = {"u_light": LIGHT, "u_up": UP, "u_albedo": COLOURS["albedo"],
             "u_lightColor": COLOURS["light_color"], "u_skyColor": COLOURS["sky_color"]}
    return run_probe(ctx, dialect, dsa, normals, uvw, volume, fragment="dialect_bounce", vec3s=vec3s)


def _dialect_case(rng):
    dsa = random_dsa(rng, 256).astype(np.float32)
    normals = random_normals(rng, 256).astype(np.float32)
    uvw = rng.uniform(-0.1, 1.1, (256, 3)).astype(np.float32)
    volume = random_volume(rng, (4, 5, 6))
    lobes = evaluate.directed_bounce_lobes(dsa, LIGHT, UP)
    bounce = evaluate.volume_bounce_local(volume, uvw, normals, LIGHT, UP, **COLOURS)
    return dsa, normals, uvw, volume, lobes, bounce


@pytest.mark.parametrize("dialect", ["330", "410", "450"])
def test_desktop_dialects_compile_and_match_numpy(ctx, rng, dialect):
    dsa, normals, uvw, volume, lobes, bounce = _dialect_case(rng)
    out = _run_dialect(ctx, dialect, dsa, normals, uvw, volume)
    np.testing.assert_allclose(out[:, :2], lobes, atol=TOL)
    np.testing.assert_allclose(out[:, 2:], bounce[:, :2], atol=TOL)
    assert (bounce[:, 0] > 0).sum() > 50


def test_es300_runs_on_the_gl_context_where_supported(ctx, rng):
    if "GL_ARB_ES3_compatibility" not in ctx.gl.extensions:
        pytest.skip(f"{ctx.renderer} lacks GL_ARB_ES3_compatibility (glslang still checks ES 3.00 below)")
    dsa, normals, uvw, volume, lobes, bounce = _dialect_case(rng)
    out = _run_dialect(ctx, "es300", dsa, normals, uvw, volume)
    np.testing.assert_allclose(out[:, :2], lobes, atol=TOL)
    np.testing.assert_allclose(out[:, 2:], bounce[:, :2], atol=TOL)


@pytest.mark.parametrize("lobe", [0, 1])
def test_es300_compiles_with_glslang(tmp_path, lobe):
    if GLSLANG is None:
        message = "glslangValidator not found: apt-get install glslang-tools (.ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    source = build_source("tools/dialect_bounce_es300.frag", {"AO_BOUNCE_LOBE": lobe})
    assert source.lstrip().startswith("#version 300 es")
    assert "AOGPU_AO_BOUNCE_GLSL" in source and "AOGPU_AO_VOLUME_GLSL" in source
    path = tmp_path / "shader.frag"
    path.write_text(source)
    r = subprocess.run([GLSLANG, "-S", "frag", str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bounce_library_includes_only_the_ao_library():
    source = read_source("lib/ao_bounce.glsl")
    includes = [line.strip() for line in source.splitlines() if line.strip().startswith("#include")]
    assert includes == ['#include "lib/ao_volume.glsl"']
    assert ("vec3 aoVolumeBounce(sampler3D volume, mat4 worldToVolume, vec3 worldPos, vec3 worldNormal,"
            in source)


# -- per-volume albedo: a BakeOptions field, in the metadata of every format ---------------------
def _coloured_box(colour, kind="vertex"):
    import trimesh

    box = trimesh.creation.box()
    if kind == "vertex":
        box.visual.vertex_colors = colour
    else:
        box.visual.face_colors = colour
    return box


def test_albedo_comes_from_the_option_the_mesh_or_the_default(ctx, tmp_path):
    import aogpu
    from aogpu.mesh import DEFAULT_ALBEDO, srgb_to_linear

    red = _coloured_box([255, 0, 0, 255])
    vol = aogpu.bake(red, 8, context=ctx)
    assert vol.settings["albedo_source"] == "vertex colours"
    np.testing.assert_allclose(vol.albedo, [1.0, 0.0, 0.0])
    vol = aogpu.bake(red, 8, albedo=(0.2, 0.4, 0.6), context=ctx)
    assert vol.albedo == (0.2, 0.4, 0.6) and vol.settings["albedo_source"] == "option"
    plain = aogpu.bake((np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]])), 8, context=ctx)
    assert plain.albedo == DEFAULT_ALBEDO and plain.settings["albedo_source"] == "default"
    # Face colours, half the faces (and so half the area) one colour: the mean is of linear values.
    colours = np.tile([0, 0, 255, 255], (12, 1))
    colours[:6] = [128, 128, 128, 255]
    mesh = aogpu.load_mesh(_coloured_box(colours, "face"))
    grey = float(srgb_to_linear(128 / 255))
    np.testing.assert_allclose(mesh.albedo, [grey / 2, grey / 2, (grey + 1) / 2])
    assert mesh.albedo_source == "face colours"


def test_texture_albedo_is_sampled_and_trimesh_placeholder_is_not_a_colour(shared_meshes):
    import trimesh
    from PIL import Image

    import aogpu

    box = trimesh.creation.box()
    box.visual = trimesh.visual.TextureVisuals(uv=np.full((len(box.vertices), 2), 0.5),
                                               image=Image.new("RGB", (4, 4), (0, 255, 0)))
    mesh = aogpu.load_mesh(box)
    assert mesh.albedo_source == "texture"
    np.testing.assert_allclose(mesh.albedo, [0.0, 1.0, 0.0])
    # spot.obj has UVs but no material; trimesh then invents a grey 2x2 image.
    assert aogpu.load_mesh(shared_meshes / "spot.obj").albedo is None


def test_albedo_travels_through_every_format(ctx, tmp_path):
    import aogpu
    from aogpu.export import write

    vol = aogpu.bake(_coloured_box([255, 0, 0, 255]), 8, albedo=(0.7, 0.2, 0.1), context=ctx)
    for name in ("v.npz", "v.ktx2", "v.exr", "v.raw"):
        write(vol, tmp_path / name)
        back = aogpu.load(tmp_path / name)
        assert back.albedo == (0.7, 0.2, 0.1) and back.settings["albedo_source"] == "option", name


def test_albedo_is_validated_and_in_the_key():
    import aogpu
    from aogpu import GridError, BakeOptions
    from aogpu.cli import build_parser

    for bad in ((1.2, 0, 0), (0.5, 0.5), "red", (float("nan"), 0, 0), (-0.1, 0, 0)):
        with pytest.raises(GridError, match="albedo must be three numbers"):
            BakeOptions(albedo=bad)
    red, blue = aogpu.load_mesh(_coloured_box([255, 0, 0, 255])), aogpu.load_mesh(_coloured_box([0, 0, 255, 255]))
    assert red.digest == blue.digest                    # same geometry: only the albedo differs
    assert BakeOptions().key(red) != BakeOptions().key(blue)
    grey = aogpu.load_mesh(_coloured_box([255, 0, 0, 255]).copy())
    assert BakeOptions(albedo=(0.5, 0.5, 0.5)).key(grey) == BakeOptions().key(aogpu.load_mesh((grey.vertices, grey.faces)))
    args = build_parser().parse_args(["bake", "m.obj", "--albedo", "0.8,0.1,0"])
    assert BakeOptions.from_args(args).albedo == (0.8, 0.1, 0.0)
    args = build_parser().parse_args(["bake", "m.obj", "--albedo", "0.3"])
    assert BakeOptions.from_args(args).albedo == (0.3, 0.3, 0.3)


# -- the first-bounce ground truth ---------------------------------------------------------------
def _rect_form_factor(x0, x1, y0, y1, h):
    """Point-to-parallel-rectangle form factor: a receiver at the origin facing +z, the
    rectangle [x0, x1] x [y0, y1] at height h (sums of the corner formula, signed)."""
    def corner(x, y):
        sx, sy = np.sign(x), np.sign(y)
        x, y = abs(x) / h, abs(y) / h
        return sx * sy * (x / np.sqrt(1 + x * x) * np.arctan(y / np.sqrt(1 + x * x))
                          + y / np.sqrt(1 + y * y) * np.arctan(x / np.sqrt(1 + y * y))) / (2 * np.pi)
    return corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0)


def _plates(*rects):
    """Horizontal plates (x0, x1, y0, y1, z), two triangles each, as one mesh."""
    from aogpu.mesh import load_mesh

    v, f = [], []
    for x0, x1, y0, y1, z in rects:
        k = len(v)
        v += [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
        f += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return load_mesh((np.array(v, float), np.array(f)))


def test_first_bounce_of_a_lit_plate_is_its_form_factor_times_the_cosine():
    from aogpu import groundtruth as gt

    mesh = _plates((-1, 1, -1, 1, 1.0))
    form_factor = _rect_form_factor(-1, 1, -1, 1, 1.0)                # 0.554
    points, normals = np.zeros((40, 3)), np.tile([0.0, 0.0, 1.0], (40, 1))
    hits = gt.embree_intersector(mesh)
    light = np.array([0.6, 0.0, -0.8])                                # lights the underside at 0.8
    # Sky "below" (up = -z): the underside's whole hemisphere is open sky, so sky = occlusion.
    t = gt.first_bounce(hits, mesh, points, normals, light, np.array([0.0, 0.0, -1.0]), rays=512, seed=3)
    assert t.occlusion.mean() == pytest.approx(form_factor, abs=0.01)
    assert t.sun.mean() == pytest.approx(0.8 * form_factor, abs=0.01)
    assert t.sky.mean() == pytest.approx(form_factor, abs=0.01)
    assert 0 < t.sun_stderr.mean() < 0.02
    # Sky above and light above: the underside sees neither (the ground blocks its sky).
    t = gt.first_bounce(hits, mesh, points, normals, -light, np.array([0.0, 0.0, 1.0]), rays=64, seed=3)
    assert t.sun.max() == 0.0 and t.sky.max() == 0.0 and t.occlusion.mean() > 0.4
    np.testing.assert_allclose(t.bounce(0.5, 2.0, 1.0), 0.0)
    np.testing.assert_allclose(t.indirect(0.5, 2.0, 1.0), 1.0 - t.occlusion)


def test_first_bounce_shadow_rays_see_a_blocker():
    from aogpu import groundtruth as gt

    # A blocker at z = 0.5 for x >= 0.6 shadows the plate where x >= 0.225 (the shadow ray along
    # (0.6, 0, -0.8) drops 0.5 in z over 0.375 in x); the receiver also sees the blocker's lit
    # underside directly (x / z >= 1.2, beside the plate's x / z <= 1).
    mesh = _plates((-1, 1, -1, 1, 1.0), (0.6, 10, -10, 10, 0.5))
    lit_plate = _rect_form_factor(-1, 0.225, -1, 1, 1.0)
    blocker = _rect_form_factor(0.6, 10, -10, 10, 0.5)
    points, normals = np.zeros((40, 3)), np.tile([0.0, 0.0, 1.0], (40, 1))
    t = gt.first_bounce(gt.embree_intersector(mesh), mesh, points, normals, np.array([0.6, 0.0, -0.8]),
                        np.array([0.0, 0.0, -1.0]), rays=512, seed=5)
    assert t.sun.mean() == pytest.approx(0.8 * (lit_plate + blocker), abs=0.01)
    assert t.occlusion.mean() == pytest.approx(_rect_form_factor(-1, 1, -1, 1, 1.0) + blocker, abs=0.01)


def test_first_bounce_refuses_bad_settings():
    from aogpu import AogpuError, groundtruth as gt

    mesh = _plates((-1, 1, -1, 1, 1.0))
    hits = gt.embree_intersector(mesh)
    p, n = np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(AogpuError, match="above the ground"):
        gt.first_bounce(hits, mesh, p, n, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(AogpuError, match="even number"):
        gt.first_bounce(hits, mesh, p, n, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), rays=7)


def test_bounce_ground_truth_is_cached_and_the_bench_prints_its_table(tmp_path, shared_meshes):
    from aogpu import groundtruth as gt
    import aogpu
    from aogpu.bench.bounce import mesh_light, run, to_markdown
    from aogpu.mesh import load_mesh
    from aogpu.options import BakeOptions

    mesh = load_mesh(shared_meshes / "spot.obj")
    light = mesh_light("+y")
    first, cached = gt.bounce_ground_truth(mesh, "+y", light, 50, 32, cache=tmp_path)
    again, cached_again = gt.bounce_ground_truth(mesh, "+y", light, 50, 32, cache=tmp_path)
    assert not cached and cached_again
    np.testing.assert_array_equal(first.sun, again.sun)
    points, _ = gt.make_receivers(mesh, "+y", 50)["ground"]
    np.testing.assert_array_equal(first.points, points)       # the accuracy bench's ground receivers
    assert first.occlusion.max() > 0.3 and first.sky.max() > 0.0
    rows, renderer = run([shared_meshes / "spot.obj"], BakeOptions(resolution=8), receivers=50, rays=32,
                         use_cache=False)
    text = to_markdown(rows, renderer, BakeOptions(resolution=8), 50, 32)
    assert renderer in text and "| spot |" in text and "sphere" in text
    assert rows[0]["no_bounce"] > 0 and rows[0]["zero_bounce_only"] > rows[0]["truth_noise"]
    assert "(sweep propagation)" in text
    solid_angle = BakeOptions(resolution=8, propagation="solid-angle")  # the AO term both sides use
    solid, _ = run([shared_meshes / "spot.obj"], solid_angle, receivers=50, rays=32, use_cache=False)
    assert solid[0]["ao_rmse"] != rows[0]["ao_rmse"] and solid[0]["truth_bounce_mean"] == rows[0]["truth_bounce_mean"]
    assert "(solid-angle propagation)" in to_markdown(solid, renderer, solid_angle, 50, 32)
    with pytest.raises(aogpu.MeshError, match="grey albedo"):
        run([shared_meshes / "spot.obj"], BakeOptions(resolution=8, albedo=(0.9, 0.1, 0.1)))


# -- the renderer: --bounce and Renderer(bounce=True) ---------------------------------------------
def test_renderer_bounce_matches_the_numpy_mirror_and_tints_the_ground(ctx):
    import aogpu
    from aogpu.render.renderer import Renderer
    from aogpu.render.scene import SceneObject, placement
    from aogpu.render.transforms import rotation, translation
    from conftest import mesh_path
    from test_render import ground_scene

    mesh = aogpu.load_mesh(mesh_path("teapot"))
    volume = aogpu.bake(mesh, 16, context=ctx)
    red = SceneObject(mesh, volume, translation((0.3, 0.0, -0.2)) @ rotation((0, 1, 0), 30) @ placement(mesh, "y"),
                      albedo=(0.9, 0.1, 0.05))
    scene = ground_scene(red, half=4.0)
    scene.objects[0].albedo = red.albedo
    with Renderer((128, 96), ctx) as r:
        light = r.render(scene, output="bounce", bounce=True)[..., :3]
        world = r.render(scene, output="data")[..., 1:].reshape(-1, 3)
        plain = r.render(scene)
        bounced = r.render(scene, bounce=True)
        with pytest.raises(aogpu.SceneError, match="bounce=True"):
            r.render(scene, output="bounce")
    lights = scene.lights
    o = scene.objects[0]
    want = evaluate.volume_bounce_world(o.volume.data, o.world_to_volume(), world, np.tile([0, 1.0, 0], (len(world), 1)),
                                        lights.direction(), (0, 1.0, 0), o.albedo, lights.key_color, lights.ambient)
    assert (want[:, 0] > 1e-3).sum() > 500
    np.testing.assert_allclose(light.reshape(-1, 3), want, atol=1e-4)
    # The ground under the red model turns red: more red added than green or blue.
    added = (bounced - plain)[..., :3].reshape(-1, 3)
    assert added.min() >= 0.0 and added[:, 0].max() > 0.02
    assert added[:, 0].sum() > 5 * added[:, 1].sum() and added[:, 0].sum() > 5 * added[:, 2].sum()


def test_cli_render_bounce_writes_three_panels(tmp_path, capsys):
    from PIL import Image

    from aogpu.cli import main
    from conftest import mesh_path

    out = tmp_path / "bounce.png"
    rc = main(["render", str(mesh_path("spot")), "-o", str(out), "-r", "16", "--size", "96x72", "--bounce",
               "--albedo", "0.9,0.1,0.05", "--no-labels"])
    assert rc == 0 and str(out) in capsys.readouterr().out
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape[0] == 72 and image.shape[1] >= 3 * 96
    panel = image[:, 2 * image.shape[1] // 3 + 4:]                  # the bounce light: red
    assert panel[..., 0].sum() > 3 * panel[..., 1].sum()
