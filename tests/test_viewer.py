"""The viewer: its state logic without a window, and frames drawn through moderngl-window's
headless (EGL) window compared with the offscreen renderer's image of the same scene."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFilter

from aogpu.errors import SceneError
from aogpu.render.renderer import Renderer, to_uint8
from aogpu.render.transforms import transform_points
from aogpu.viewer.state import (KEY_HELP, MAX_OBJECTS, RESOLUTIONS, ViewerState)
from aogpu.options import BakeOptions
from aogpu.volume import AOVolume

from conftest import mesh_path

SIZE = (256, 192)


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def fake_baker(calls: list):
    """Stands in for the GPU bake in pure-logic tests: an empty volume on the mesh's box."""
    def baker(mesh, settings: BakeOptions, keep_octants: bool) -> AOVolume:
        calls.append((mesh.name, settings, keep_octants))
        n = settings.resolution
        lo, hi = mesh.bounds
        octants = np.zeros((8, n, n, n), np.float32) if keep_octants else None
        return AOVolume(np.zeros((n, n, n, 4), np.float32), np.stack([lo - 0.1, hi + 0.1]), octants=octants,
                        timings={"upload": 0.001, "voxelize": 0.002, "sweep": 0.003, "encode": 0.001,
                                 "readback": 0.0005, "total": 0.0075})
    return baker


# -- state logic (no GL) ----------------------------------------------------------------------

def test_load_place_and_bake_requests():
    calls: list = []
    clock = FakeClock()
    s = ViewerState(fake_baker(calls), clock=clock)
    assert s.load_mesh(mesh_path("plant2")) and s.load_mesh(mesh_path("teapot"))
    assert [o.name for o in s.objects] == ["plant2.obj", "teapot.obj"] and s.selected == 1
    assert s.objects[0].up == "z" and s.objects[1].up == "y"        # auto up, as `aogpu render`
    # Each stands on the ground, largest side 1, side by side without overlapping.
    boxes = [transform_points(o.model, o.mesh.vertices) for o in s.objects]
    for p in boxes:
        assert abs(p[:, 1].min()) < 1e-9
        assert np.ptp(p, axis=0).max() == pytest.approx(1.0)
    assert boxes[0][:, 0].max() < boxes[1][:, 0].min()
    assert s.needs_bake and s.pending() == [0, 1]
    clock.t += 0.25
    assert s.process() == [0, 1] and not s.needs_bake
    assert [c[1].resolution for c in calls] == [32, 32]
    assert s.presented() == pytest.approx(0.25)          # request -> frame on screen
    assert s.presented() is None                         # once per change
    assert "voxelize 2.0" in " ".join(s.status_lines(0.02))


def test_settings_rebake_and_moves_do_not():
    calls: list = []
    s = ViewerState(fake_baker(calls), clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    s.process()
    vol = s.objects[0].volume
    s.move_object(0, 0.3, -0.2)
    s.rotate_object(0, 30.0)
    s.move_selected(0.1, 0.0)
    assert not s.needs_bake and s.objects[0].volume is vol
    np.testing.assert_allclose(s.objects[0].position, [0.4, -0.2])
    assert s.objects[0].yaw == 30.0
    for n in RESOLUTIONS:
        s.set_resolution(n)
        assert s.pending() == [0]
        s.process()
        assert s.objects[0].volume.resolution == (n, n, n)
    with pytest.raises(SceneError):
        s.set_resolution(48)
    assert s.settings == BakeOptions(resolution=128)        # the library's defaults otherwise
    s.set_combine("willmott")
    s.cycle_combine()
    assert s.settings.combine == "average" and s.needs_bake
    s.toggle_two_sided(); s.cycle_voxelize_method(); s.cycle_sweep_method()
    s.process()
    assert calls[-1][1] == BakeOptions(resolution=128, combine="average", two_sided=True, voxelize_method="raster", sweep_method="rows")
    n = len(calls)
    s.rebake(); s.process()
    assert len(calls) == n + 1
    # The octant slice needs the swept octants: one more bake keeping them.
    s.set_slice_mode("octant")
    assert s.needs_bake
    s.process()
    assert calls[-1][2] is True and s.objects[0].volume.octants is not None


def test_failed_mesh_and_failed_bake_keep_running():
    calls: list = []
    s = ViewerState(fake_baker(calls), clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    s.process()
    assert not s.load_mesh("/nonexistent/thing.obj")
    assert len(s.objects) == 1
    assert any("thing.obj" in t and err for t, err in s.current_messages())

    def broken(mesh, settings, keep):
        from aogpu.errors import GridError
        raise GridError("resolution exceeds this device")

    old = s.objects[0].volume
    s.baker = broken
    s.set_resolution(64)
    s.process()
    assert s.objects[0].volume is old and not s.needs_bake          # not retried every frame
    assert any("exceeds" in t for t, _ in s.current_messages())
    with pytest.raises(SceneError):
        s.set_slice_mode("bogus")


def test_load_next_cycles_the_folder_and_limits_objects(tmp_path):
    for name in ("a.obj", "b.obj"):
        (tmp_path / name).write_text((mesh_path("teapot")).read_text())
    (tmp_path / "notes.txt").write_text("not a mesh")
    s = ViewerState(clock=FakeClock())
    assert not s.load_next_mesh()                       # nothing loaded yet: an error, no crash
    s.load_mesh(tmp_path / "a.obj")
    s.load_next_mesh()
    s.load_next_mesh()
    assert [o.name for o in s.objects] == ["a.obj", "b.obj", "a.obj"]
    s.files_dropped([tmp_path / "b.obj"] * (MAX_OBJECTS - 3) + [tmp_path / "a.obj"])
    assert len(s.objects) == MAX_OBJECTS
    assert any(str(MAX_OBJECTS) in t for t, _ in s.current_messages())
    s.remove_selected()
    assert len(s.objects) == MAX_OBJECTS - 1 and s.selected == MAX_OBJECTS - 2


def test_pick_and_drag_move_the_object_over_the_ground():
    s = ViewerState(clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    s.load_mesh(mesh_path("spot"))
    aspect = 4 / 3
    # Project each object's centre to NDC and pick there.
    cam = s.view.camera()
    vp = cam.projection(aspect) @ cam.view()
    for i, o in enumerate(s.objects):
        c = transform_points(o.model, o.mesh.bounds).mean(axis=0)
        clip = vp @ np.append(c, 1.0)
        x, y = clip[:2] / clip[3]
        assert s.pick(x, y, aspect) == i
    assert s.pick(0.0, 0.99, aspect) is None            # the sky
    # Drag object 0: its ground point follows the cursor's ground point.
    o = s.objects[0]
    c = transform_points(o.model, o.mesh.bounds).mean(axis=0)
    clip = vp @ np.append(c, 1.0)
    x, y = clip[:2] / clip[3]
    start = o.position.copy()
    g0 = s.ground_point(x, y, aspect)
    assert s.begin_drag(x, y, aspect) and s.selected == 0
    s.drag_to(x + 0.1, y - 0.05, aspect)
    s.end_drag()
    g1 = s.ground_point(x + 0.1, y - 0.05, aspect)
    np.testing.assert_allclose(o.position - start, g1 - g0, atol=1e-9)
    assert not s.begin_drag(0.0, 0.99, aspect)          # empty: the window orbits instead


def test_camera_and_slice_controls():
    s = ViewerState(clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    eye = s.view.camera().eye.copy()
    s.orbit(30.0, 100.0)
    assert s.view.elevation == 89.0                     # never over the top
    s.zoom(0.5)
    s.pan(0.1, 0.0)
    assert not np.allclose(s.view.camera().eye, eye)
    with pytest.raises(SceneError):
        s.zoom(0.0)
    s.reset_camera()
    np.testing.assert_allclose(s.view.camera().eye, eye)
    s.set_slice_mode("W")
    p = s.slice_position
    s.tick(0.4)
    assert s.slice_position == pytest.approx(p + 0.1)
    s.tick(10.0)
    assert 0.0 <= s.slice_position <= 1.0               # bounces inside the box
    s.move_slice(-2.0)
    assert s.slice_position == 0.0 and not s.slice_moving
    s.cycle_slice_axis(); s.next_octant()
    assert (s.slice_axis, s.slice_octant) == ("y", 1)
    assert len(KEY_HELP) >= 10


def test_scene_matches_state():
    s = ViewerState(fake_baker([]), clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    s.load_mesh(mesh_path("spot"))
    s.process()
    s.rotate_object(1, 45.0)
    scene = s.scene()
    assert len(scene.volumes) == 2
    for so, o in zip(scene.objects, s.objects):
        np.testing.assert_allclose(so.model, o.model)
        assert so.volume is o.volume and so.visible
    s.toggle_coverage()
    assert not any(o.visible for o in s.scene().objects) and len(s.scene().volumes) == 2


# -- frames through moderngl-window's headless window ---------------------------------------------

@pytest.fixture(scope="module")
def viewer():
    mglw = pytest.importorskip("moderngl_window")
    from aogpu.gl.context import Context
    from aogpu.viewer.app import make_baker, make_coverage
    from aogpu.viewer.draw import ViewerRenderer

    wnd = mglw.get_local_window_cls("headless")(gl_version=(4, 3), size=SIZE, backend="egl")
    wctx = Context.wrap(wnd.ctx)
    draw = ViewerRenderer(wctx)
    yield wnd, wctx, draw, make_baker(wctx), make_coverage(wctx)
    draw.release()
    wctx.release()
    wnd.destroy()


def _frame(viewer, state, text=None) -> np.ndarray:
    wnd, _, draw, _, _ = viewer
    draw.draw(state, wnd.fbo, None, text)
    return draw.read(wnd.fbo)


def _offscreen(ctx, state) -> np.ndarray:
    ctx.make_current()
    with Renderer(SIZE, ctx) as r:
        return to_uint8(r.render(state.scene(), ao=state.ao, output=state.render_output(),
                                 form_factor=state.form_factor))


def _box_mask(state, dilate: int = 3) -> np.ndarray:
    """Pixels covered by the projected volume boxes (the overlays' whole extent), dilated."""
    cam = state.view.camera()
    vp = cam.projection(SIZE[0] / SIZE[1]) @ cam.view()
    img = Image.new("L", SIZE, 0)
    draw = ImageDraw.Draw(img)
    for o in state.objects:
        lo, hi = o.volume.bounds
        corners = np.array([[(hi if c & 1 else lo)[0], (hi if c & 2 else lo)[1], (hi if c & 4 else lo)[2]]
                            for c in range(8)])
        clip = np.c_[transform_points(o.model, corners), np.ones(8)] @ vp.T
        ndc = clip[:, :2] / clip[:, 3:]
        px = np.c_[(ndc[:, 0] + 1) / 2 * SIZE[0], (1 - ndc[:, 1]) / 2 * SIZE[1]]
        from aogpu.render.geometry import _hull_2d
        draw.polygon([tuple(p) for p in _hull_2d(px)], fill=255)
    img = img.filter(ImageFilter.MaxFilter(2 * dilate + 1))
    return np.asarray(img) > 0


@contextmanager
def baked_back(s):
    """The module's tests share ``plant_state``: after the block, bake it as it was."""
    original = s.settings
    try:
        yield
    finally:
        s.settings = original
        s.process()
        assert not s.needs_bake


@pytest.fixture(scope="module")
def plant_state(viewer):
    _, _, _, baker, coverage = viewer
    s = ViewerState(baker, coverage)
    assert s.load_mesh(mesh_path("plant2"))
    s.process()
    s.zoom(2.0)          # far enough that the volume's box leaves most of the frame alone
    return s


@pytest.mark.parametrize("mode", ["ao", "no-ao", "ao-term", "ao-fast"])
def test_frame_matches_offscreen_renderer(viewer, ctx, plant_state, mode):
    s = plant_state
    s.ao, s.ao_only = mode != "no-ao", mode == "ao-term"
    if mode == "ao-fast":
        s.toggle_form_factor()
    try:
        frame = _frame(viewer, s)
        ref = _offscreen(ctx, s)
    finally:
        s.ao, s.ao_only, s.form_factor = True, False, "exact"
    diff = np.abs(frame.astype(int) - ref.astype(int))
    assert diff.max() <= 1, f"{mode}: window frame differs from the offscreen image by up to {diff.max()}"
    object_pixels = np.abs(frame.astype(int) - np.median(frame, axis=(0, 1))).max(axis=2) > 20
    assert object_pixels.mean() > 0.005                  # the plant is in the picture


def test_ao_changes_the_frame(viewer, plant_state):
    s = plant_state
    with_ao = _frame(viewer, s)
    s.toggle_ao()
    without = _frame(viewer, s)
    s.toggle_ao()
    darker = (without.astype(int) - with_ao.astype(int)).sum(axis=2) > 6
    assert darker.mean() > 0.01                          # the contact shadow and the plant's own AO


@pytest.mark.parametrize("mode", ["box", "slice-W", "slice-direction", "slice-octant", "coverage"])
def test_overlay_modes_draw_only_inside_the_volume(viewer, ctx, plant_state, mode):
    s = plant_state
    if mode == "box":
        s.toggle_box()
    elif mode == "coverage":
        s.toggle_coverage()
    else:
        s.set_slice_mode(mode.split("-")[1])
        s.slice_moving = False
    try:
        s.process()                                      # octants / coverage when the mode needs them
        assert not s.needs_bake
        frame = _frame(viewer, s)
        ref = _offscreen(ctx, s)
        mask = _box_mask(s)
    finally:
        s.show_box = s.show_coverage = False
        s.slice_mode = "off"
    changed = np.abs(frame.astype(int) - ref.astype(int)).max(axis=2) > 1
    assert changed.sum() > 200, f"{mode}: the overlay drew (almost) nothing"
    outside = changed & ~mask
    assert mask.mean() < 0.5                             # the check below means something
    assert outside.sum() == 0, f"{mode}: {outside.sum()} pixels changed outside the volume's box"


def test_octant_slices_differ(viewer, plant_state):
    s = plant_state
    s.set_slice_mode("octant")
    s.slice_moving = False
    s.process()
    try:
        frames = []
        for k in (0, 7):
            s.slice_octant = k
            frames.append(_frame(viewer, s))
    finally:
        s.slice_mode, s.slice_octant = "off", 0
    assert np.abs(frames[0].astype(int) - frames[1].astype(int)).max() > 30


def test_moving_objects_matches_offscreen_without_rebake(viewer, ctx):
    _, _, _, baker, coverage = viewer
    calls = []

    def counting(mesh, settings, keep):
        calls.append(settings)
        return baker(mesh, settings, keep)

    s = ViewerState(counting, coverage)
    s.load_mesh(mesh_path("teapot"))
    s.load_mesh(mesh_path("spot"))
    s.process()
    assert len(calls) == 2
    before = _frame(viewer, s)
    s.move_object(1, -0.5, 0.3)                          # against the teapot: volumes overlap
    s.rotate_object(0, 60.0)
    assert not s.needs_bake
    frame = _frame(viewer, s)
    ref = _offscreen(ctx, s)
    assert len(calls) == 2
    assert np.abs(frame.astype(int) - ref.astype(int)).max() <= 1
    assert np.abs(frame.astype(int) - before.astype(int)).max() > 30


def test_rebake_reaches_the_frame(viewer, plant_state):
    s = plant_state
    a = _frame(viewer, s)
    s.set_resolution(16)
    s.process()
    try:
        assert s.objects[0].volume.resolution == (16, 16, 16)
        assert set(s.last_bake["timings"]) >= {"upload", "voxelize", "sweep", "encode", "readback"}
        b = _frame(viewer, s)
    finally:
        s.set_resolution(32)
        s.process()
    assert np.abs(a.astype(int) - b.astype(int)).max() > 3


def test_text_panel_stays_in_its_corner(viewer, ctx, plant_state):
    from aogpu.viewer.app import panel_lines
    from aogpu.viewer.overlay import text_panel

    s = plant_state
    s.error("a failing mesh: shown, not fatal")
    panel = text_panel(panel_lines(s, 0.02), size=11)
    h, w = panel.shape[:2]
    frame = _frame(viewer, s, panel)
    ref = _offscreen(ctx, s)
    changed = np.abs(frame.astype(int) - ref.astype(int)).max(axis=2) > 1
    ys, xs = np.nonzero(changed)
    assert len(ys) > 500
    assert ys.max() < 8 + h and xs.max() < 8 + w and ys.min() >= 8 and xs.min() >= 8


def test_cli_view_headless_runs_frames_and_survives_a_bad_mesh(tmp_path):
    pytest.importorskip("moderngl_window")
    import json

    from aogpu.cli import main

    log = tmp_path / "frames.jsonl"
    rc = main(["view", str(mesh_path("teapot")), str(tmp_path / "missing.obj"), "--window", "headless",
               "--size", "320x240", "--frames", "4", "--log", str(log), "-r", "16"])
    assert rc == 0
    frames = [json.loads(x) for x in log.read_text().splitlines()]
    assert len(frames) == 4
    assert frames[0]["latency"] is not None and frames[0]["settings"].startswith("16^3")
    assert frames[0]["renderer"] and "renderer" not in frames[1]
    assert set(frames[0]["bake"]) >= {"voxelize", "sweep", "encode"}


def test_cli_view_rejects_bad_options(capsys):
    from aogpu.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["view", str(mesh_path("teapot")), "-r", "48"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
    # A composition without the solid angle is refused before any window opens.
    assert main(["view", str(mesh_path("teapot")), "--window", "headless", "--composition", "visibility-finer"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "propagation" in err[0]


def test_bounce_key_matches_the_offscreen_renderer_and_changes_the_frame(viewer, ctx, plant_state):
    s = plant_state
    s.toggle_bounce()
    try:
        frame = _frame(viewer, s)
        ctx.make_current()
        with Renderer(SIZE, ctx) as r:
            ref = to_uint8(r.render(s.scene(), ao=s.ao, form_factor=s.form_factor, bounce=True))
        assert "bounce" in s.status_lines(0.01)[0]
    finally:
        s.toggle_bounce()
    without = _frame(viewer, s)
    assert np.abs(frame.astype(int) - ref.astype(int)).max() <= 1
    brighter = (frame.astype(int) - without.astype(int)).sum(axis=2) > 2
    assert brighter.mean() > 0.002                       # the plant's light on the ground and itself
    assert (frame.astype(int) >= without.astype(int) - 1).all()   # light is only added
    assert any(k == "N" for k, _ in KEY_HELP)


def test_shadow_key_rebakes_with_distance_and_matches_the_offscreen_renderer(viewer, ctx, plant_state):
    s = plant_state
    without = _frame(viewer, s)
    with baked_back(s):
        s.toggle_shadows()
        try:
            assert s.needs_bake and s.settings.distance    # the fields come from a bake
            s.process()
            assert all(o.volume.distance is not None for o in s.objects)
            assert "shadows" in s.status_lines(0.01)[0]
            frame = _frame(viewer, s)
            ctx.make_current()
            with Renderer(SIZE, ctx) as r:
                ref = to_uint8(r.render(s.scene(), ao=s.ao, form_factor=s.form_factor, shadows=True))
        finally:
            s.toggle_shadows()
        assert not s.needs_bake                              # off: the fields stay, no re-bake
        assert np.abs(_frame(viewer, s).astype(int) - without.astype(int)).max() <= 1
        assert np.abs(frame.astype(int) - ref.astype(int)).max() <= 1
        darker = (without.astype(int) - frame.astype(int)).sum(axis=2) > 6
        assert darker.mean() > 0.002                         # the plant's shadow on the ground
        assert (frame.astype(int) <= without.astype(int) + 1).all()   # a shadow only takes light away
        assert any(k == "U" for k, _ in KEY_HELP)


def test_propagation_key_switches_the_bakes_and_skips_the_octant_slice():
    calls: list = []
    s = ViewerState(fake_baker(calls), clock=FakeClock())
    s.load_mesh(mesh_path("teapot"))
    s.set_slice_mode("octant")
    s.process()
    assert calls[-1][2] is True                           # the sweep keeps its octants
    s.cycle_propagation()
    assert s.settings.propagation == "solid-angle" and s.needs_bake
    assert s.slice_mode == "W"                            # no octants to slice any more
    assert "solid-angle" in s.settings.describe()
    s.process()
    assert calls[-1][1].propagation == "solid-angle" and calls[-1][2] is False
    with pytest.raises(SceneError, match="no swept octants"):
        s.set_slice_mode("octant")
    seen = []
    for _ in range(6):
        s.cycle_slice()
        seen.append(s.slice_mode)
    assert "octant" not in seen and {"off", "W", "direction"} <= set(seen)
    assert not s.needs_bake                               # slices alone bake nothing
    s.cycle_propagation()                                 # the solid angle composed by visibility
    assert (s.settings.propagation, s.settings.composition) == ("solid-angle", "visibility-finer")
    assert s.needs_bake and "visibility-finer" in s.settings.describe()
    s.process()
    assert calls[-1][1].composition == "visibility-finer"
    s.cycle_propagation()                                 # and with each cell's own surface exact
    assert (s.settings.propagation, s.settings.composition) == ("solid-angle", "visibility-finer-own")
    s.process()
    assert calls[-1][1].composition == "visibility-finer-own"
    s.cycle_propagation()
    assert (s.settings.propagation, s.settings.composition) == ("sweep", "bands") and s.needs_bake
    s.set_slice_mode("octant")                            # the sweep's again
    with pytest.raises(SceneError, match="propagation and composition"):
        s.set_propagation("sweep", "visibility-finer")
    assert any(k == "I" for k, _ in KEY_HELP)


def test_solid_angle_bakes_reach_the_frame_as_the_offscreen_renderer_draws_them(viewer, ctx, plant_state):
    s = plant_state
    swept = _frame(viewer, s)
    with baked_back(s):
        s.cycle_propagation()
        s.process()
        assert all(o.volume.settings.get("propagation") == "solid-angle" for o in s.objects)
        frame = _frame(viewer, s)
        ref = _offscreen(ctx, s)
    assert np.abs(frame.astype(int) - ref.astype(int)).max() <= 1
    # The solid angle darkens the ground right under and beside the plant (its contact shadow)
    # more than the sweep does; since stop 25's area tensor its foliage is lighter than it was
    # (plant2's over-count), so the frame as a whole is not darker.
    assert ((swept.astype(int) - frame.astype(int)).sum(axis=2) > 6).mean() > 0.005


def test_cli_view_starts_with_the_propagation_asked_for(tmp_path):
    pytest.importorskip("moderngl_window")
    import json

    from aogpu.cli import main

    log = tmp_path / "frames.jsonl"
    assert main(["view", str(mesh_path("teapot")), "--window", "headless", "--size", "160x120",
                 "--frames", "2", "--log", str(log), "-r", "16", "--propagation", "solid-angle"]) == 0
    first = json.loads(log.read_text().splitlines()[0])
    assert first["settings"].startswith("16^3 solid-angle ")
    assert main(["view", str(mesh_path("teapot")), "--window", "headless", "--size", "160x120", "--frames", "2",
                 "--log", str(log), "-r", "16", "--propagation", "solid-angle", "--composition", "visibility-finer"]) == 0
    first = json.loads(log.read_text().splitlines()[0])
    assert first["settings"].startswith("16^3 solid-angle+visibility-finer ")
