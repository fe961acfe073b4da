"""`aogpu view` in a real X window: Xvfb, the pyglet window, key presses from xdotool,
screenshots from the viewer's P key and of the X screen itself (Pillow's ImageGrab).

Marked ``xvfb`` (not in the default run): ``apt-get install -y xvfb xdotool`` and
``pip install -e ".[test]"``, then ``python -m pytest -m xvfb``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import mesh_path

pytestmark = pytest.mark.xvfb

SIZE = (1280, 720)
#: Rows below the text panel with the key help hidden (about 9 lines of 16 pixels).
PANEL_BOTTOM = 240


def _need(tool: str, package: str) -> str:
    path = shutil.which(tool)
    if path is None:
        message = f"{tool} not found: apt-get install -y {package} (.ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)  # CI must run the real-window test, never skip it
        pytest.skip(message)
    return path


@pytest.fixture
def display():
    """An Xvfb server on a free display; stopped by its own pid afterwards."""
    xvfb = _need("Xvfb", "xvfb")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", f"{SIZE[0]}x{SIZE[1]}x24",
                             "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    pid = proc.pid
    try:
        with os.fdopen(read_fd) as f:
            number = f.readline().strip()           # Xvfb writes the display once it is ready
        assert number.isdigit(), f"Xvfb (pid {pid}) did not report a display"
        yield f":{number}"
    finally:
        os.kill(pid, 15)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(pid, 9)
            proc.wait()


class Viewer:
    def __init__(self, display: str, tmp: Path) -> None:
        self.display, self.tmp = display, tmp
        self.log = tmp / "frames.jsonl"
        self.shots = tmp / "shots"
        self.shots.mkdir()
        env = dict(os.environ, DISPLAY=display)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "aogpu.cli", "view", str(mesh_path("plant2")), "--size", f"{SIZE[0]}x{SIZE[1]}",
             "--screenshots", str(self.shots), "--log", str(self.log)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.xdotool = _need("xdotool", "xdotool")
        self.wait(lambda f: len(f) >= 3, "the first frames")
        out = self._xdo("search", "--sync", "--name", "aogpu view")
        self.window = out.split()[0]
        self._xdo("windowfocus", "--sync", self.window)

    def _xdo(self, *args: str) -> str:
        return subprocess.run([self.xdotool, *args], env=dict(os.environ, DISPLAY=self.display), check=True,
                              capture_output=True, text=True, timeout=30).stdout

    def frames(self) -> list[dict]:
        if not self.log.exists():
            return []
        return [json.loads(line) for line in self.log.read_text().splitlines() if line.endswith("}")]

    def wait(self, cond, what: str, timeout: float = 60.0) -> list[dict]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise AssertionError(f"viewer exited ({self.proc.returncode}) waiting for {what}: "
                                     + self.proc.stdout.read().decode(errors="replace")[-2000:])
            f = self.frames()
            if cond(f):
                return f
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}")

    def key(self, name: str, settle_frames: int = 3) -> dict:
        """Press ``name`` and wait until a few frames after it have been drawn."""
        n = len(self.frames())
        self._xdo("key", name)
        return self.wait(lambda f: len(f) >= n + settle_frames, f"frames after key {name}")[-1]

    def screenshot(self) -> tuple[np.ndarray, np.ndarray]:
        """(the viewer's own P screenshot, a grab of the X screen), both (H, W, 3) uint8."""
        from PIL import Image, ImageGrab

        before = set(self.shots.glob("aogpu-view-*.png"))
        self.key("p", settle_frames=1)
        end = time.monotonic() + 30
        while not (set(self.shots.glob("aogpu-view-*.png")) - before) and time.monotonic() < end:
            time.sleep(0.05)
        new = sorted(set(self.shots.glob("aogpu-view-*.png")) - before)
        assert new, "P wrote no screenshot"
        own = np.asarray(Image.open(new[0]).convert("RGB"))
        screen = np.asarray(ImageGrab.grab(xdisplay=self.display).convert("RGB"))
        return own, screen

    def screen_matches(self, own: np.ndarray, tries: int = 10) -> float:
        """Smallest fraction of pixels differing between ``own`` and grabs of the X screen,
        below the text panel (which shows "screenshot PATH" only from the next frame on)."""
        from PIL import ImageGrab

        best = 1.0
        for _ in range(tries):
            screen = np.asarray(ImageGrab.grab(xdisplay=self.display).convert("RGB"))
            best = min(best, _differs(own[PANEL_BOTTOM:], screen[PANEL_BOTTOM:]))
            if best < 0.002:
                break
            time.sleep(0.1)
        return best

    def drag(self, start: tuple[int, int], end: tuple[int, int], steps: int = 6) -> None:
        """Left-button drag from ``start`` to ``end`` (window pixels), in a few moves."""
        self._xdo("mousemove", "--window", self.window, str(start[0]), str(start[1]))
        self._xdo("mousedown", "1")
        for i in range(1, steps + 1):
            x = start[0] + (end[0] - start[0]) * i // steps
            y = start[1] + (end[1] - start[1]) * i // steps
            self._xdo("mousemove", "--window", self.window, str(x), str(y))
            n = len(self.frames())
            self.wait(lambda f: len(f) > n, "a frame during the drag")
        self._xdo("mouseup", "1")

    def close(self) -> int:
        if self.proc.poll() is None:
            self._xdo("key", "Escape")
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, 9)
                self.proc.wait()
        return self.proc.returncode


def _not_blank(img: np.ndarray) -> None:
    assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200


def _differs(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 8).mean())


def test_view_plant2_in_xvfb(display, tmp_path):
    _need("xdotool", "xdotool")
    v = Viewer(display, tmp_path)
    try:
        v.key("h")                                    # help off: more of the scene is visible
        on, screen_on = v.screenshot()
        assert on.shape == (SIZE[1], SIZE[0], 3)
        _not_blank(on)
        _not_blank(screen_on)
        # The X screen shows what the viewer drew (the frame-time text may have changed since).
        assert v.screen_matches(on) < 0.002
        assert v.key("a")["ao"] is False
        off, screen_off = v.screenshot()
        assert _differs(on, off) > 0.005 and _differs(screen_on, screen_off) > 0.005
        v.key("a")
        v.key("b")
        box, _ = v.screenshot()
        assert _differs(on, box) > 0.002
        v.key("m")                                    # slice still, so screenshots are comparable
        assert v.key("s")["slice"] == "W"
        sliced, _ = v.screenshot()
        assert _differs(box, sliced) > 0.01
        # Drag the plant (under the screen centre, where the camera looks) to the right.
        before = v.frames()[-1]["positions"][0]
        n = len(v.frames())
        v.drag((SIZE[0] // 2, SIZE[1] // 2), (SIZE[0] // 2 + 150, SIZE[1] // 2))
        f = v.wait(lambda f: len(f) >= n + 3 and f[-1]["positions"][0] != before, "the plant to move")
        assert f[-1]["positions"][0][0] > before[0] + 0.1            # right on screen is +x here
        assert all(x["latency"] is None for x in f[n:])               # moved, not re-baked
        moved, _ = v.screenshot()
        assert _differs(sliced, moved) > 0.01
        v.key("3", settle_frames=1)
        last = v.wait(lambda f: any(x["latency"] is not None and x["settings"].startswith("64^3") for x in f),
                      "the 64^3 re-bake on screen")[-1]
        assert last["settings"].startswith("64^3")
        _not_blank(v.screenshot()[0])
    finally:
        rc = v.close()
    assert rc == 0
