"""``python -m aogpu.bench.viewer [MESH] [--size 1280x720]``: the viewer's frame time with AO on
and off, and the bake-to-screen latency per resolution, in a real window.

Starts its own Xvfb (stopped by its pid), runs ``aogpu view`` with ``--log``, drives it with
xdotool (Debian ``xvfb``, ``xdotool``) and reads the per-frame log. Frame time is the wall time
between frames (draw, text panel, swap; vsync off). Latency is from the frame that saw the key
press to the end of the first frame showing the new bake (the bake runs between frames on the
window's context; ``glFinish`` after the swap).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _tool(name: str, package: str) -> str:
    path = shutil.which(name)
    if path is None:
        sys.exit(f"{name} not found: apt-get install -y {package}")
    return path


def start_xvfb(size: tuple[int, int]) -> tuple[subprocess.Popen, str]:
    r, w = os.pipe()
    proc = subprocess.Popen([_tool("Xvfb", "xvfb"), "-displayfd", str(w), "-screen", "0", f"{size[0]}x{size[1]}x24",
                             "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    return proc, f":{number}"


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, 15)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, 9)
            proc.wait()


def _frames(log: Path) -> list[dict]:
    if not log.exists():
        return []
    return [json.loads(x) for x in log.read_text().splitlines() if x.endswith("}")]


def _wait(log: Path, viewer: subprocess.Popen, cond, timeout: float = 120.0) -> list[dict]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if viewer.poll() is not None:
            sys.exit(f"the viewer exited with {viewer.returncode}")
        f = _frames(log)
        if cond(f):
            return f
        time.sleep(0.05)
    sys.exit("timed out waiting for the viewer")


def run(mesh: str, size: tuple[int, int], frames: int, repeats: int) -> str:
    xdotool = _tool("xdotool", "xdotool")
    xvfb, display = start_xvfb(size)
    env = dict(os.environ, DISPLAY=display)
    tmp = Path(tempfile.mkdtemp(prefix="aogpu-bench-viewer-"))
    log = tmp / "frames.jsonl"
    viewer = subprocess.Popen([sys.executable, "-m", "aogpu.cli", "view", mesh, "--size", f"{size[0]}x{size[1]}",
                               "--log", str(log), "--no-help"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    renderer = "?"

    def key(k: str) -> None:
        subprocess.run([xdotool, "key", k], env=env, check=True, timeout=30)

    def frame_times(n: int) -> list[float]:
        start = len(_frames(log))
        f = _wait(log, viewer, lambda f: len(f) >= start + n + 5)
        return [x["seconds"] for x in f[start + 5:start + 5 + n]]      # skip frames near the key

    try:
        renderer = _wait(log, viewer, lambda f: len(f) >= 10)[0].get("renderer", "?")
        win = subprocess.run([xdotool, "search", "--sync", "--name", "aogpu view"], env=env, check=True,
                             capture_output=True, text=True, timeout=30).stdout.split()[0]
        subprocess.run([xdotool, "windowfocus", "--sync", win], env=env, check=True, timeout=30)
        on = frame_times(frames)
        key("a")
        off = frame_times(frames)
        key("a")
        latency: dict[int, list[float]] = {32: [], 64: []}
        bake: dict[int, list[float]] = {32: [], 64: []}
        for _ in range(repeats):
            for n, k in ((64, "3"), (32, "2")):
                start = len(_frames(log))
                key(k)
                f = _wait(log, viewer, lambda f: any(x["latency"] is not None for x in f[start:]))
                hit = next(x for x in f[start:] if x["latency"] is not None)
                latency[n].append(hit["latency"])
                bake[n].append(hit["bake"]["total"])
    finally:
        if viewer.poll() is None:
            subprocess.run([xdotool, "key", "Escape"], env=env, timeout=30)
            try:
                viewer.wait(timeout=20)
            except subprocess.TimeoutExpired:
                stop(viewer)
        stop(xvfb)
        shutil.rmtree(tmp, ignore_errors=True)

    med = statistics.median
    lines = [f"aogpu view {Path(mesh).name} at {size[0]}x{size[1]} under Xvfb | GL_RENDERER {renderer} "
             "(the window's context)",
             "| what | median ms | min ms | max ms | n |", "|---|---|---|---|---|"]
    for name, xs in (("frame, AO on", on), ("frame, AO off", off)):
        lines.append(f"| {name} | {med(xs) * 1e3:.1f} | {min(xs) * 1e3:.1f} | {max(xs) * 1e3:.1f} | {len(xs)} |")
    for n in (32, 64):
        xs, bs = latency[n], bake[n]
        lines.append(f"| bake to screen, {n}^3 | {med(xs) * 1e3:.1f} | {min(xs) * 1e3:.1f} | {max(xs) * 1e3:.1f} | {len(xs)} |")
        lines.append(f"| of which bake, {n}^3 | {med(bs) * 1e3:.1f} | {min(bs) * 1e3:.1f} | {max(bs) * 1e3:.1f} | {len(bs)} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m aogpu.bench.viewer", description=__doc__.split("\n\n")[0])
    p.add_argument("mesh", nargs="?", default=str(Path("..") / "shared" / "meshes" / "plant2.obj"))
    p.add_argument("--size", default="1280x720")
    p.add_argument("--frames", type=int, default=60, help="frames timed per AO setting (default 60)")
    p.add_argument("--repeats", type=int, default=5, help="re-bakes per resolution (default 5)")
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    if not Path(args.mesh).is_file():
        sys.exit(f"mesh not found: {args.mesh}")
    print(run(args.mesh, (w, h), args.frames, args.repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
