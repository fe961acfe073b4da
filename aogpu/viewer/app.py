"""``aogpu view``: the window. It maps input to :class:`~aogpu.viewer.state.ViewerState`
methods, runs pending bakes between frames on the window's own GL context, and draws with
:class:`~aogpu.viewer.draw.ViewerRenderer`. Needs the ``viewer`` extra (moderngl-window and
pyglet or glfw).
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np
from PIL import Image

from ..atomic import atomic_path
from ..bake import bake
from ..errors import AogpuError, ContextError
from ..gl.context import Context
from ..grid import Grid
from ..mesh import Mesh
from ..options import BakeOptions
from .. import voxelize as voxelize_stage
from .draw import ViewerRenderer
from .overlay import DIM, ERROR, WHITE, text_panel
from .state import KEY_HELP, ViewerState

#: Window backends ``--window`` accepts (moderngl-window names); ``headless`` draws on EGL.
WINDOWS = ("pyglet", "glfw", "headless")
#: Seconds between refreshes of the text panel (Pillow redraws it; not every frame).
TEXT_REFRESH = 0.25


def make_baker(ctx: Context) -> Callable[[Mesh, BakeOptions, bool], object]:
    """A :data:`~aogpu.viewer.state.Baker` running ``aogpu.bake`` on ``ctx``."""
    def baker(mesh: Mesh, s: BakeOptions, keep_octants: bool):
        return bake(mesh, s.replace(keep_octants=keep_octants), context=ctx)
    return baker


def make_coverage(ctx: Context) -> Callable[[Mesh, Grid, BakeOptions], tuple]:
    """A :data:`~aogpu.viewer.state.CoverageFn`: the bake's own voxelise stage on ``ctx``,
    returning (covered (nz, ny, nx) bool, largest octant seed (nz, ny, nx) float32)."""
    def coverage(mesh: Mesh, grid: Grid, s: BakeOptions) -> tuple:
        ctx.make_current()
        method = voxelize_stage.choose_method(ctx, s.voxelize_method)
        uploaded = voxelize_stage.upload(ctx, grid, mesh, method)
        try:
            cov = voxelize_stage.voxelize(ctx, grid, uploaded, s.two_sided)
            try:
                seeds = voxelize_stage.read_seeds(grid, cov)
                covered = voxelize_stage.read_covered(grid, cov)
            finally:
                cov.release()
        finally:
            uploaded.release()
        return covered, seeds.max(axis=0)
    return coverage


def panel_lines(state: ViewerState, frame_seconds: Optional[float]) -> list[tuple[str, tuple]]:
    """What the text panel shows: status, messages (errors in red), the key help."""
    lines = [(t, WHITE) for t in state.status_lines(frame_seconds)]
    lines += [(t, ERROR if is_error else DIM) for t, is_error in state.current_messages()]
    if state.show_help:
        lines.append(("", WHITE))
        lines += [(f"{k}\t{v}", DIM) for k, v in KEY_HELP]
    else:
        lines.append(("H: key help", DIM))
    return lines


def _panel_shape(lines: list[tuple[str, tuple]]) -> tuple:
    """The panel's lines with every digit masked: equal when only numbers changed."""
    return tuple((_DIGITS.sub("#", text), colour) for text, colour in lines)


_DIGITS = re.compile(r"\d")


def screenshot_path(folder: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in range(1000):
        p = folder / f"aogpu-view-{stamp}-{n:03d}.png"
        if not p.exists():
            return p
    raise AogpuError(f"too many screenshots in {folder} this second")


def save_png(image: np.ndarray, path: Path) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)    # a picture, not a secret: the usual file mode
    return path


class KeyMap:
    """Key -> state method, built from the window's key constants."""

    def __init__(self, keys, state: ViewerState) -> None:
        s = state
        step = 0.05
        self.actions: dict = {
            keys.A: s.toggle_ao, keys.T: s.toggle_ao_only, keys.N: s.toggle_bounce, keys.U: s.toggle_shadows, keys.K: s.toggle_form_factor, keys.B: s.toggle_box, keys.V: s.toggle_coverage,
            keys.S: s.cycle_slice, keys.X: s.cycle_slice_axis, keys.O: s.next_octant,
            keys.COMMA: lambda: s.move_slice(-step), keys.PERIOD: lambda: s.move_slice(step),
            keys.M: s.toggle_slice_motion,
            keys.NUMBER_1: lambda: s.set_resolution(16), keys.NUMBER_2: lambda: s.set_resolution(32),
            keys.NUMBER_3: lambda: s.set_resolution(64), keys.NUMBER_4: lambda: s.set_resolution(128),
            keys.C: s.cycle_combine, keys.D: s.toggle_two_sided, keys.I: s.cycle_propagation,
            keys.G: s.cycle_voxelize_method,
            keys.W: s.cycle_sweep_method, keys.ENTER: s.rebake,
            keys.L: s.load_next_mesh, keys.DELETE: s.remove_selected,
            keys.P: s.request_screenshot, keys.F: s.frame_all, keys.R: s.reset_camera,
            keys.H: s.toggle_help, keys.F1: s.toggle_help, keys.ESCAPE: s.request_quit,
            keys.TAB: s.select_next,
            keys.LEFT: lambda: s.move_selected(-step, 0.0), keys.RIGHT: lambda: s.move_selected(step, 0.0),
            keys.UP: lambda: s.move_selected(0.0, -step), keys.DOWN: lambda: s.move_selected(0.0, step),
            keys.Q: lambda: s.rotate_selected(15.0), keys.E: lambda: s.rotate_selected(-15.0),
        }
        self.press = keys.ACTION_PRESS

    def __call__(self, key, action, modifiers) -> None:
        if action != self.press:
            return
        fn = self.actions.get(key)
        if fn is not None:
            fn()


class MouseMap:
    """Mouse -> state: left drag moves the object under the cursor or orbits, right or
    middle drag pans, the wheel zooms."""

    def __init__(self, wnd, state: ViewerState) -> None:
        self.wnd, self.state = wnd, state

    def _ndc(self, x: float, y: float) -> tuple[float, float, float]:
        w, h = self.wnd.size
        return 2.0 * x / w - 1.0, 1.0 - 2.0 * y / h, w / h

    def press(self, x, y, button) -> None:
        if button == 1:
            self.state.begin_drag(*self._ndc(x, y))

    def release(self, x, y, button) -> None:
        if button == 1:
            self.state.end_drag()

    def drag(self, x, y, dx, dy) -> None:
        w, h = self.wnd.size
        buttons = self.wnd.mouse_states
        if buttons.left and self.state.dragging:
            self.state.drag_to(*self._ndc(x, y))
        elif buttons.left:
            self.state.orbit(-dx * 0.4, dy * 0.4)
        elif buttons.right or buttons.middle:
            self.state.pan(dx / h, -dy / h)

    def scroll(self, x_offset, y_offset) -> None:
        self.state.zoom(0.9 ** float(y_offset))


def open_window(kind: str, size: tuple[int, int], vsync: bool = False):
    """A moderngl-window window of ``kind`` with an OpenGL 4.3+ core context."""
    if kind not in WINDOWS:
        raise ContextError(f"window must be one of {', '.join(WINDOWS)}, not {kind!r}")
    try:
        import moderngl_window as mglw  # lazy: optional third-party (the viewer extra)
    except ImportError:
        raise ContextError("aogpu view needs moderngl-window: pip install 'aogpu[viewer]'") from None
    try:
        cls = mglw.get_local_window_cls(kind)
        extra = {"backend": "egl"} if kind == "headless" else {}
        return cls(title="aogpu view", gl_version=(4, 3), size=size, vsync=vsync, resizable=True, **extra)
    except AogpuError:
        raise
    except Exception as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ContextError(f"could not open a {kind} window with OpenGL 4.3: {first} "
                           "(is DISPLAY set? under no display use Xvfb or --window headless)") from None


def run(meshes: Sequence[str], size: tuple[int, int] = (1280, 720), window: str = "pyglet",
        up: str = "auto", resolution: int = 32, screenshot_dir: str | Path = ".",
        frames: int = 0, log: Optional[str | Path] = None, help_on: bool = True,
        spread: tuple[str, str] = ("sweep", "bands")) -> int:
    """Open the viewer on ``meshes`` and run until the window closes (or ``frames`` frames
    have been drawn, when > 0). ``log`` writes one JSON line per frame (frame time, AO,
    bake-to-screen latency when a change reached the screen). ``spread`` is the bakes' first
    propagation and composition (one of :data:`~aogpu.viewer.state.SPREADS`; the I key
    switches them)."""
    wnd = open_window(window, size)
    ctx = Context.wrap(wnd.ctx)
    state = ViewerState(make_baker(ctx), make_coverage(ctx))
    state.show_help = help_on
    state.set_resolution(resolution)
    if tuple(spread) != (state.settings.propagation, state.settings.composition):
        state.set_propagation(*spread)
    for m in meshes:
        state.load_mesh(m, up=up)
    folder = Path(screenshot_dir)
    keymap, mouse = KeyMap(wnd.keys, state), MouseMap(wnd, state)
    wnd.key_event_func = keymap
    wnd.mouse_press_event_func = mouse.press
    wnd.mouse_release_event_func = mouse.release
    wnd.mouse_drag_event_func = mouse.drag
    wnd.mouse_scroll_event_func = mouse.scroll
    wnd.files_dropped_event_func = lambda x, y, paths: state.files_dropped(paths)
    wnd.exit_key = None  # Esc goes through the state like every other key
    draw = ViewerRenderer(ctx)
    log_file = open(log, "w") if log else None
    frame_avg: Optional[float] = None
    text, text_at, text_shape = None, -1.0, None
    last = time.perf_counter()
    count = 0
    try:
        while not wnd.is_closing and not state.quit_requested:
            now = time.perf_counter()
            dt, last = now - last, now
            if count:
                frame_avg = dt if frame_avg is None else 0.9 * frame_avg + 0.1 * dt
            state.tick(dt)
            baking = state.needs_bake
            state.process()
            lines = panel_lines(state, frame_avg)
            # Numbers (frame time, stage times) refresh every TEXT_REFRESH; anything else a key
            # changed (help, modes, settings) at once, so a screenshot never shows the old panel.
            shape = _panel_shape(lines)
            if state.show_text and (text is None or baking or now - text_at > TEXT_REFRESH or shape != text_shape):
                text, text_at, text_shape = text_panel(lines, size=12), now, shape
            viewport = (0, 0) + tuple(wnd.buffer_size)
            draw.draw(state, wnd.fbo, viewport, text if state.show_text else None)
            if state.screenshot_requested:
                state.screenshot_requested = False
                try:
                    path = save_png(draw.read(wnd.fbo, viewport), screenshot_path(folder))
                    state.note(f"screenshot {path}")
                except AogpuError as exc:
                    state.error(str(exc))
            wnd.swap_buffers()
            latency = None
            if baking:
                ctx.gl.finish()
                latency = state.presented()
            count += 1
            if log_file is not None:
                first = {"renderer": ctx.renderer, "window": window} if count == 1 else {}
                log_file.write(json.dumps({**first, "frame": count, "seconds": dt, "ao": state.ao,
                                           "ao_only": state.ao_only, "bounce": state.bounce,
                                           "shadows": state.shadows, "slice": state.slice_mode,
                                           "coverage": state.show_coverage, "settings": state.settings.describe(),
                                           "latency": latency, "selected": state.selected,
                                           "positions": [[round(float(v), 4) for v in o.position] + [o.yaw]
                                                         for o in state.objects],
                                           "bake": state.last_bake["timings"] if latency is not None and state.last_bake else None}) + "\n")
                log_file.flush()
            if frames and count >= frames:
                break
    finally:
        if log_file is not None:
            log_file.close()
        draw.release()
        ctx.release()
        wnd.destroy()
    return 0
