"""The offscreen renderer: physical sanity, moving objects, the CLI. No reference images here
(those are in test_golden.py)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from aogpu import bake, evaluate, load_mesh
from aogpu.cli import main
from aogpu.errors import SceneError
from aogpu.models import demo_model
from aogpu.render.figure import View, standard_scene
from aogpu.render.geometry import choose_up, corner_normals
from aogpu.render.renderer import Renderer, to_uint8
from aogpu.render.scene import Camera, Ground, Scene, SceneObject, placement, turn_about_up
from aogpu.render.transforms import (rotation, scaling, similarity_scale, transform_points,
                                     translation, up_rotation)

from conftest import mesh_path

SIZE = (160, 120)


@pytest.fixture(scope="module")
def teapot(ctx):
    mesh = load_mesh(mesh_path("teapot"))
    return mesh, bake(mesh, 24, context=ctx)


@pytest.fixture(scope="module")
def renderer(ctx):
    with Renderer(SIZE, ctx) as r:
        yield r


def top_down(centre, half: float) -> Camera:
    """Orthographic camera straight down onto the ground (up on screen is -z)."""
    centre = np.asarray(centre, float)
    return Camera(eye=centre + [0, 10 * half, 0], target=centre, up=np.array([0.0, 0.0, -1.0]),
                  near=0.1, far=20 * half, ortho_half_height=half)


def ground_scene(obj: SceneObject, half: float) -> Scene:
    """Only the ground, seen from above; ``obj``'s volume still darkens it."""
    hidden = SceneObject(obj.mesh, obj.volume, obj.model, visible=False)
    return Scene([hidden], top_down((0, 0, 0), half), ground=Ground(0.0, 4 * half))


def ground_occlusion(renderer: Renderer, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    data = renderer.render(scene, output="data")
    return data[..., 0], data[..., 1:]


# -- geometry helpers ----------------------------------------------------------------------
@pytest.mark.parametrize("name,up", [("plant2", "z"), ("fandisk", "-z"), ("teapot", "y"),
                                     ("stanford-bunny", "y"), ("spot", "y")])
def test_auto_up_axis_of_the_shared_meshes(name, up):
    assert choose_up(load_mesh(mesh_path(name))) == up


@pytest.mark.parametrize("up", ["x", "y", "z", "-x", "-y", "-z"])
def test_up_rotation_takes_the_axis_to_world_y(up):
    axis = np.zeros(3)
    axis["xyz".index(up[-1])] = -1.0 if up.startswith("-") else 1.0
    np.testing.assert_allclose(up_rotation(up)[:3, :3] @ axis, [0, 1, 0], atol=1e-12)


def test_model_matrices_must_be_similarities(teapot):
    mesh, volume = teapot
    assert similarity_scale(translation((1, 2, 3)) @ rotation((1, 1, 0), 30) @ scaling(2.5)) == pytest.approx(2.5)
    with pytest.raises(SceneError, match="uniformly"):
        SceneObject(mesh, volume, np.diag([1.0, 2.0, 1.0, 1.0]))
    with pytest.raises(SceneError, match="mirror"):
        SceneObject(mesh, volume, np.diag([-1.0, 1.0, 1.0, 1.0]))


def test_corner_normals_keep_creases_and_smooth_the_rest():
    box = load_mesh(demo_model())
    normals = corner_normals(box.vertices, box.faces)
    assert np.allclose(np.linalg.norm(normals, axis=2), 1.0)
    tri = box.triangles
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    # Every corner normal stays within the crease angle of its face (no averaging across edges).
    cos = np.einsum("fcj,fj->fc", normals, face)
    assert cos.min() > np.cos(np.radians(35.0)) - 1e-9


# -- physical sanity -------------------------------------------------------------------------
def test_ground_under_the_model_is_darker_than_far_ground(renderer, teapot):
    mesh, volume = teapot
    obj = SceneObject(mesh, volume, placement(mesh, "y"))
    scene = ground_scene(obj, half=6.0)
    lit = to_uint8(renderer.render(scene)).astype(float).mean(axis=2)
    plain = to_uint8(renderer.render(scene, ao=False)).astype(float).mean(axis=2)
    h, w = lit.shape
    centre = lit[h // 2 - 5:h // 2 + 5, w // 2 - 5:w // 2 + 5].mean()
    far = lit[:10, :10].mean()
    assert centre < far - 10, (centre, far)
    # Without AO the ground is uniform: the darkening is the AO term's doing.
    assert plain.max() - plain.min() <= 1


def test_receivers_outside_every_volume_get_exactly_zero(renderer, teapot):
    mesh, volume = teapot
    a = SceneObject(mesh, volume, placement(mesh, "y"))
    b = a.moved(translation((5.0, 0.0, 1.0)) @ rotation((0, 1, 0), 60) @ scaling(0.7))
    scene = ground_scene(a, half=9.0)
    scene.objects.append(SceneObject(b.mesh, b.volume, b.model, visible=False))
    occ, world = ground_occlusion(renderer, scene)
    inside = np.zeros(occ.shape, bool)
    for o in scene.objects:
        uvw = transform_points(o.world_to_volume(), world.reshape(-1, 3)).reshape(world.shape)
        inside |= np.all((uvw >= -1e-4) & (uvw <= 1 + 1e-4), axis=-1)
    assert inside.sum() > 1000 and (~inside).sum() > 1000
    assert np.all(occ[~inside] == 0.0)
    assert (occ[inside] > 0.0).mean() > 0.5


def test_occlusion_stays_in_unit_interval_everywhere(renderer, teapot, ctx):
    mesh, volume = teapot
    plant = load_mesh(mesh_path("plant2"))
    plant_volume = bake(plant, 24, context=ctx)
    scene, _ = standard_scene(mesh, volume, View(distance=1.6))
    scene.objects.append(SceneObject(plant, plant_volume, translation((2.0, 0.0, 0.5)) @ placement(plant, "z")))
    occ = renderer.render(scene, output="data")[..., 0]
    assert np.all(np.isfinite(occ))
    assert occ.min() >= 0.0 and occ.max() <= 1.0
    assert occ.max() > 0.5  # the scene does have strong occlusion somewhere


def test_ground_occlusion_matches_the_numpy_mirror(renderer, teapot):
    mesh, volume = teapot
    a = SceneObject(mesh, volume, placement(mesh, "y"))
    b = a.moved(translation((2.5, 0.0, 0.5)) @ rotation((0, 1, 0), 45))
    scene = ground_scene(a, half=6.0)
    scene.objects.append(SceneObject(b.mesh, b.volume, b.model, visible=False))
    occ, world = ground_occlusion(renderer, scene)
    points = world.reshape(-1, 3)
    up = np.tile([0.0, 1.0, 0.0], (len(points), 1))
    visibility = np.ones(len(points))
    for o in scene.objects:
        visibility *= 1.0 - evaluate.volume_occlusion_world(o.volume.data, o.world_to_volume(), points, up)
    want = (1.0 - visibility).reshape(occ.shape)
    both = (want > 0) & (occ > 0)
    assert both.sum() > 1000                       # the volumes overlap on the ground: product used
    np.testing.assert_allclose(occ, want, atol=1e-4)


def test_ao_off_gives_the_plain_image_exactly(renderer, teapot):
    mesh, volume = teapot
    scene, _ = standard_scene(mesh, volume)
    plain = renderer.render(scene, ao=False)
    zero_strength = renderer.render(scene, ao=True, ao_strength=0.0)
    assert np.array_equal(plain, zero_strength)
    empty = type(volume)(data=np.zeros_like(volume.data), bounds=volume.bounds)
    scene_empty = Scene([SceneObject(mesh, empty, scene.objects[0].model)], scene.camera, scene.lights, scene.ground)
    assert np.array_equal(plain, renderer.render(scene_empty, ao=True))
    with_ao = renderer.render(scene, ao=True)
    assert np.abs(with_ao - plain).max() > 0.1     # and AO on does change it


# -- moving objects --------------------------------------------------------------------------
def centroid(occ: np.ndarray, world: np.ndarray) -> np.ndarray:
    w = occ.ravel()
    return (world.reshape(-1, 3)[:, [0, 2]] * w[:, None]).sum(axis=0) / w.sum()


def test_contact_shadow_follows_the_object(renderer, teapot):
    mesh, volume = teapot
    base = SceneObject(mesh, volume, placement(mesh, "y"))
    before = centroid(*ground_occlusion(renderer, ground_scene(base, half=9.0)))
    uploads = len(renderer._textures)
    for shift in [(2.0, 0.0, -1.0), (-1.5, 0.0, 2.5)]:
        moved = base.moved(translation(shift))
        after = centroid(*ground_occlusion(renderer, ground_scene(moved, half=9.0)))
        np.testing.assert_allclose(after - before, np.array(shift)[[0, 2]], atol=0.05)
    # Turned 90 degrees about up around the origin, the centroid turns with it.
    turned = base.moved(turn_about_up(90.0))
    after = centroid(*ground_occlusion(renderer, ground_scene(turned, half=9.0)))
    np.testing.assert_allclose(after, [before[1], -before[0]], atol=0.05)
    # Scaled up, the shadow spreads: its second moment grows by about the scale squared.
    occ1, world1 = ground_occlusion(renderer, ground_scene(base, half=9.0))
    occ2, world2 = ground_occlusion(renderer, ground_scene(base.moved(scaling(1.5)), half=9.0))

    def spread(occ, world):
        c = centroid(occ, world)
        d = world.reshape(-1, 3)[:, [0, 2]] - c
        return (occ.ravel() * (d ** 2).sum(axis=1)).sum() / occ.sum()

    assert spread(occ2, world2) / spread(occ1, world1) == pytest.approx(1.5 ** 2, rel=0.1)
    assert len(renderer._textures) == uploads      # the same texture: nothing re-baked or re-uploaded


def test_turning_scene_and_camera_together_gives_the_same_image(renderer, teapot):
    mesh, volume = teapot
    scene, _ = standard_scene(mesh, volume)
    scene.objects[0] = scene.objects[0].moved(translation((0.3, 0.0, -0.2)))   # off-centre on purpose
    scene.ground.center = (0.0, 0.0)
    first = to_uint8(renderer.render(scene)).astype(int)
    turned = to_uint8(renderer.render(scene.transformed(turn_about_up(90.0)))).astype(int)
    diff = np.abs(first - turned)
    assert diff.mean() <= 0.25, diff.mean()
    assert (diff.max(axis=2) > 8).mean() <= 0.002
    # The object alone turned (camera kept) gives a different picture: the test can fail.
    alone = Scene([scene.objects[0].moved(turn_about_up(90.0))], scene.camera, scene.lights, scene.ground)
    assert np.abs(to_uint8(renderer.render(alone)).astype(int) - first).mean() > 2


# -- the CLI ------------------------------------------------------------------------------
def test_cli_render_writes_the_figure(tmp_path, capsys):
    out = tmp_path / "plant.png"
    rc = main(["render", str(mesh_path("plant2")), "-o", str(out), "-r", "16", "--size", "96x72"])
    assert rc == 0
    line = capsys.readouterr().out.strip()
    assert "up z" in line and str(out) in line
    image = Image.open(out)
    assert image.size[1] == 72 and image.size[0] >= 5 * 96


def test_cli_render_bakes_with_the_propagation_asked_for(tmp_path, capsys):
    images = {}
    for propagation in ("sweep", "solid-angle"):
        out = tmp_path / f"{propagation}.png"
        assert main(["render", str(mesh_path("plant2")), "-o", str(out), "-r", "16", "--size", "96x72",
                     "--no-labels", "--propagation", propagation]) == 0
        images[propagation] = np.asarray(Image.open(out).convert("RGB")).astype(int)
    capsys.readouterr()
    # The same figure but for the volume: the solid angle's AO differs from the sweep's.
    assert images["sweep"].shape == images["solid-angle"].shape
    assert np.abs(images["sweep"] - images["solid-angle"]).max() > 8


def test_cli_render_reuses_a_saved_volume(tmp_path, capsys):
    vol = tmp_path / "teapot.npz"
    assert main(["bake", str(mesh_path("teapot")), "-r", "16", "-o", str(vol)]) == 0
    out = tmp_path / "t.png"
    assert main(["render", str(mesh_path("teapot")), "--volume", str(vol), "-o", str(out),
                 "--size", "64x48", "--up", "y", "--form-factor", "fast", "--no-labels"]) == 0
    assert "volume teapot.npz" in capsys.readouterr().out
    # A volume baked from another mesh does not enclose this one: refused.
    assert main(["render", str(mesh_path("plant2")), "--volume", str(vol), "-o", str(out)]) == 2


@pytest.mark.parametrize("args,message", [
    (["-o", "x.jpg"], "must end in .png"),
    (["-o", "x.png", "--size", "12"], "WIDTHxHEIGHT"),
    (["-o", "x.png", "--elevation", "95"], "elevation"),
    (["-o", "x.png", "--up", "w"], "invalid choice"),
])
def test_cli_render_errors_are_one_line(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) if "--size" in args or "--up" in args else _nothing():
        rc = main(["render", str(mesh_path("teapot")), "-r", "8", *args])
        assert rc == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())             # no partial output


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_cli_demo_writes_figure_and_slices(tmp_path, capsys):
    out, slices = tmp_path / "demo.png", tmp_path / "slices.png"
    assert main(["demo", "-r", "16", "-o", str(out), "--slices", str(slices), "--size", "80x60"]) == 0
    assert Image.open(out).size[1] == 60 and Image.open(slices).size[0] > 0
