"""`aogpu view` in a real X window: Xvfb, the pyglet window, key presses from xdotool,
screenshots from the viewer's P key and of the X screen itself (Pillow's ImageGrab).

Marked ``xvfb`` and part of the default run: ``apt-get install -y xvfb xdotool`` (``.ci/run``
does); without them it is skipped, except under ``CI=true``, where it fails.

Nothing here sleeps for a fixed time: Xvfb reports its display on a pipe once it accepts
clients (``-displayfd``, so no display number is guessed), and every other wait polls the
viewer's frame log or its screenshot folder for the frame it needs. The time limits only
catch a hang, so they are generous: a first start compiles every shader on llvmpipe, on a
machine that may be busy. Xvfb's and the viewer's output go to ``tests/output/logs/``
(``.ci/run`` prints their last lines when a run fails).
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageGrab

from conftest import LOGS, mesh_path

pytestmark = pytest.mark.xvfb

SIZE = (1280, 720)
#: Rows below the text panel with the key help hidden (about 9 lines of 16 pixels).
PANEL_BOTTOM = 240
#: Limits that only catch a hang (seconds): the first frames include compiling every shader
#: on llvmpipe with a cold Mesa cache, measured at about 10 s on an idle 2-core machine.
START_S = 300.0
WAIT_S = 180.0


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
    LOGS.mkdir(parents=True, exist_ok=True)
    log = open(LOGS / "xvfb.log", "w")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", f"{SIZE[0]}x{SIZE[1]}x24",
                             "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stdout=log, stderr=subprocess.STDOUT)
    os.close(write_fd)
    pid = proc.pid
    try:
        with os.fdopen(read_fd) as f:
            # Xvfb writes the display number once it accepts clients; EOF if it exits first.
            ready, _, _ = select.select([f], [], [], START_S)
            number = f.readline().strip() if ready else ""
        assert number.isdigit(), (f"Xvfb (pid {pid}) reported no display in {START_S:.0f} s "
                                  f"(exit code {proc.poll()}); see {LOGS / 'xvfb.log'}")
        yield f":{number}"
    finally:
        os.kill(pid, 15)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(pid, 9)
            proc.wait()
        log.close()


class Viewer:
    def __init__(self, display: str, tmp: Path) -> None:
        self.display, self.tmp = display, tmp
        self.log = tmp / "frames.jsonl"
        self.shots = tmp / "shots"
        self.shots.mkdir()
        env = dict(os.environ, DISPLAY=display)
        # Output to a file, not a pipe: a pipe nobody reads fills up and stalls the viewer.
        self.output = LOGS / "viewer.log"
        self._output = open(self.output, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "aogpu.cli", "view", str(mesh_path("plant2")), "--size", f"{SIZE[0]}x{SIZE[1]}",
             "--screenshots", str(self.shots), "--log", str(self.log)],
            env=env, stdout=self._output, stderr=subprocess.STDOUT)
        self.xdotool = _need("xdotool", "xdotool")
        self.wait(lambda f: len(f) >= 3, "the first frames", START_S)
        out = self._xdo("search", "--sync", "--name", "aogpu view")
        self.window = out.split()[0]
        self._xdo("windowfocus", "--sync", self.window)

    def _xdo(self, *args: str) -> str:
        return subprocess.run([self.xdotool, *args], env=dict(os.environ, DISPLAY=self.display), check=True,
                              capture_output=True, text=True, timeout=WAIT_S).stdout

    def frames(self) -> list[dict]:
        if not self.log.exists():
            return []
        return [json.loads(line) for line in self.log.read_text().splitlines() if line.endswith("}")]

    def wait(self, cond, what: str, timeout: float = WAIT_S) -> list[dict]:
        """Poll the frame log until ``cond(frames)``; fails if the viewer exits first."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise AssertionError(f"viewer exited ({self.proc.returncode}) waiting for {what}: "
                                     + self.output.read_text(errors="replace")[-2000:])
            f = self.frames()
            if cond(f):
                return f
            time.sleep(0.05)
        raise AssertionError(f"no {what} within {timeout:.0f} s ({len(self.frames())} frames logged); "
                             f"see {self.output}")

    def key(self, name: str, settle_frames: int = 3) -> dict:
        """Press ``name`` and wait until a few frames after it have been drawn."""
        n = len(self.frames())
        self._xdo("key", name)
        return self.wait(lambda f: len(f) >= n + settle_frames, f"frames after key {name}")[-1]

    def screenshot(self) -> tuple[np.ndarray, np.ndarray]:
        """(the viewer's own P screenshot, a grab of the X screen), both (H, W, 3) uint8."""
        before = set(self.shots.glob("aogpu-view-*.png"))
        self.key("p", settle_frames=1)
        end = time.monotonic() + WAIT_S
        while not (set(self.shots.glob("aogpu-view-*.png")) - before) and time.monotonic() < end:
            time.sleep(0.05)
        new = sorted(set(self.shots.glob("aogpu-view-*.png")) - before)
        assert new, "P wrote no screenshot"
        own = np.asarray(Image.open(new[0]).convert("RGB"))
        screen = np.asarray(ImageGrab.grab(xdisplay=self.display).convert("RGB"))
        return own, screen

    def screen_matches(self, own: np.ndarray, tries: int = 10) -> float:
        """Smallest fraction of pixels differing between ``own`` and grabs of the X screen,
        below the text panel (which shows "screenshot PATH" only from the next frame on).
        Each grab follows a newly logged frame, so the screenshot's own frame has been swapped
        onto the screen however slowly the viewer draws."""
        best = 1.0
        for _ in range(tries):
            n = len(self.frames())
            self.wait(lambda f: len(f) > n, "a frame before grabbing the screen")
            screen = np.asarray(ImageGrab.grab(xdisplay=self.display).convert("RGB"))
            best = min(best, _differs(own[PANEL_BOTTOM:], screen[PANEL_BOTTOM:]))
            if best < 0.002:
                break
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
                self.proc.wait(timeout=WAIT_S)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, 9)
                self.proc.wait()
        self._output.close()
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
