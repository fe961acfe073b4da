"""Serve examples/webgl/ on localhost and drive it in headless Chromium (Debian's /usr/bin/chromium
through Playwright; no browser download). Used by tests/test_webgl.py, and run directly to
refresh the README's screenshots:

    python tests/webgl_harness.py MESH.obj OUT_FOLDER   # writes webgl-ao-on.png, webgl-ao-off.png
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator
from urllib.parse import urlencode

REPO = Path(__file__).resolve().parents[1]
#: Chromium's console, page by page (``.ci/run`` prints its last lines when a run fails).
CONSOLE_LOG = REPO / "tests" / "output" / "logs" / "chromium-console.log"
#: Limits that only catch a hang (seconds), far above what is measured: the first start of a
#: freshly installed Chromium builds its font cache and profile (several seconds on an idle
#: machine), and SwiftShader compiles and draws on a CPU that other work may be using.
#: Playwright's own defaults (30 s for launch, navigation and every wait) are not enough then.
LAUNCH_S = 300.0
PAGE_S = 180.0
CHROMIUM = os.environ.get("AOGPU_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
# WebGL2 without a GPU: ANGLE on SwiftShader (Chromium's CPU Vulkan). Everything that would
# reach the network is off, and each run gets a fresh profile.
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
    "--disable-default-apps", "--disable-extensions", "--force-color-profile=srgb",
]


class _Handler(http.server.SimpleHTTPRequestHandler):
    """The repository at /, a data folder at /data/; quiet."""

    data_dir: Path = Path(".")

    def translate_path(self, path: str) -> str:
        clean = path.split("?", 1)[0].split("#", 1)[0]
        if clean.startswith("/data/"):
            return str(self.data_dir / Path(clean[len("/data/"):]).name)
        return super().translate_path(path)

    def log_message(self, *args) -> None:
        pass


@contextmanager
def serve(data_dir: Path) -> Iterator[str]:
    """An HTTP server on 127.0.0.1 (a free port) for the repo and ``data_dir``; yields its base URL."""
    handler = type("Handler", (_Handler,), {"data_dir": Path(data_dir)})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(REPO)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


def page_url(base: str, **query) -> str:
    return f"{base}/examples/webgl/index.html?{urlencode(query)}"


@contextmanager
def browser(user_data_dir: Path):
    """A headless Chromium (persistent context on a fresh profile folder)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(user_data_dir), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1100, "height": 760}, device_scale_factor=1, timeout=LAUNCH_S * 1e3)
        context.set_default_timeout(PAGE_S * 1e3)             # waits, clicks, screenshots
        context.set_default_navigation_timeout(PAGE_S * 1e3)  # page.goto up to the load event
        try:
            yield context
        finally:
            context.close()


def _log_console(url: str, kind: str, text: str) -> None:
    CONSOLE_LOG.parent.mkdir(parents=True, exist_ok=True)
    with open(CONSOLE_LOG, "a") as f:
        f.write(f"{kind}: {text}  [{url}]\n")


def open_page(context, url: str, timeout_s: float = PAGE_S):
    """Open ``url``, wait until the sample reports ready (or an error): the page sets
    ``window.aogpu.ready`` after its first frame; returns (page, console messages)."""
    page = context.new_page()
    messages: list[tuple[str, str]] = []

    def record(kind: str, text: str) -> None:
        messages.append((kind, text))
        _log_console(url, kind, text)

    page.on("console", lambda m: record(m.type, m.text))
    page.on("pageerror", lambda e: record("pageerror", str(e)))
    page.goto(url)
    page.wait_for_function("window.aogpu && (window.aogpu.ready || window.aogpu.error)", timeout=timeout_s * 1e3)
    return page, messages


def prepare_data(mesh: Path, out_dir: Path, resolution: int = 32, encoding: str = "rgba16f"):
    """Bake ``mesh``, export it as raw + JSON into ``out_dir`` with a copy of the mesh; returns the volume read back."""
    import aogpu
    from aogpu.export import write

    out_dir.mkdir(parents=True, exist_ok=True)
    volume = aogpu.bake(mesh, resolution)
    write(volume, out_dir / f"{mesh.stem}.raw", encoding)
    shutil.copyfile(mesh, out_dir / mesh.name)
    return aogpu.load(out_dir / f"{mesh.stem}.json")


def main(argv=None) -> int:
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--up", default="z")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        prepare_data(args.mesh, data)
        with serve(data) as base, browser(Path(tmp) / "profile") as ctx:
            for ao in ("1", "0"):
                url = page_url(base, volume=f"/data/{args.mesh.stem}.json", mesh=f"/data/{args.mesh.name}",
                               up=args.up, ao=ao, w=800, h=500)
                page, messages = open_page(ctx, url)
                state = page.evaluate("window.aogpu")
                if state["error"]:
                    raise SystemExit(f"page error: {state['error']}")
                out = args.out / f"webgl-ao-{'on' if ao == '1' else 'off'}.png"
                box = page.locator("canvas").bounding_box()
                page.screenshot(path=str(out), clip={"x": 0, "y": 0, "width": box["x"] + box["width"],
                                                     "height": box["y"] + box["height"]})
                print(out, state["info"]["renderer"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
