"""``aogpu bench passes``: where a bake's time goes, compute pass by compute pass.

Every compute dispatch the bake makes through :meth:`aogpu.gl.context.Context.compute` is
timed with ``glFinish`` before and after it, on one context, and the times of one program (one
shader file with one set of defines) are summed per bake. The table gives, per pass, the
median and the minimum over the timed bakes. The finishes serialise the passes, so the whole
``bake()`` call (the last row) is slower than without them: read the rows against each other,
and compare two builds by running both, interleaved, on the same machine. On llvmpipe GL timer
queries measure nothing, hence the finishes; on a GPU they are the better tool
(``aogpu bench stages`` reports them per stage).
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional, Sequence

import moderngl

from ..bake import bake
from ..gl.context import Context
from ..options import DEFAULTS


class _TimedProgram:
    """A compute program whose dispatches add their wall time (ms) to ``sink[label]``."""

    def __init__(self, program: moderngl.ComputeShader, label: str, ctx: Context, sink: dict):
        self._program, self._label, self._ctx, self._sink = program, label, ctx, sink

    def __getitem__(self, name):
        return self._program[name]

    def __setitem__(self, name, value):
        self._program[name] = value

    def __contains__(self, name) -> bool:
        return name in self._program

    def __getattr__(self, name):
        return getattr(self._program, name)

    def _timed(self, dispatch, *args, **kwargs) -> None:
        self._ctx.gl.finish()
        start = time.perf_counter()
        dispatch(*args, **kwargs)
        self._ctx.gl.finish()
        self._sink[self._label] = self._sink.get(self._label, 0.0) + (time.perf_counter() - start) * 1e3

    def run(self, *args, **kwargs) -> None:
        self._timed(self._program.run, *args, **kwargs)

    def run_indirect(self, *args, **kwargs) -> None:
        self._timed(self._program.run_indirect, *args, **kwargs)


def pass_label(name: str, defines: Optional[dict]) -> str:
    """A program's row label: the shader file and its defines, ``file.comp[A=1,B=0]``."""
    shown = ",".join(f"{k}={v}" for k, v in sorted((defines or {}).items()))
    return f"{Path(name).name}[{shown}]" if shown else Path(name).name


@contextmanager
def timed_passes(ctx: Context, sink: dict) -> Iterator[dict]:
    """While inside, every program ``ctx.compute`` hands out times its dispatches into
    ``sink`` (label -> ms, summed); the context is as before afterwards."""
    plain = ctx.compute

    def compute(name, defines=None):
        return _TimedProgram(plain(name, defines), pass_label(name, defines), ctx, sink)

    ctx.compute = compute  # on this context alone, not the class
    try:
        yield sink
    finally:
        del ctx.compute


def profile(mesh_path: Path, resolution: int, ctx: Context, repeats: int = 5,
            **options) -> dict[str, list[float]]:
    """Per pass label, the ms of each of ``repeats`` hot bakes (after one warm-up) of the file
    ``mesh_path`` at ``resolution`` with ``options`` (bake keywords); ``"bake() call"``
    holds the whole calls' wall time, from the file as a user's call is (read, upload and all)."""
    times: dict[str, list[float]] = defaultdict(list)
    for i in range(repeats + 1):
        sink: dict[str, float] = {}
        with timed_passes(ctx, sink):
            start = time.perf_counter()
            bake(mesh_path, resolution=resolution, context=ctx, **options)
            total = (time.perf_counter() - start) * 1e3
        if i:  # the first compiles the programs
            for label, ms in sink.items():
                times[label].append(ms)
            times["bake() call"].append(total)
    return dict(times)


def table(times: dict[str, list[float]]) -> str:
    """Markdown rows: pass, median and minimum ms, in the order the bake first ran them."""
    lines = ["| pass | median ms | min ms |", "|---|---:|---:|"]
    for label, values in times.items():
        lines.append(f"| {label} | {statistics.median(values):.2f} | {min(values):.2f} |")
    return "\n".join(lines)


def main(meshes: Sequence[Path], resolutions: Sequence[int], repeats: int = 5, backend: Optional[str] = None,
         **options) -> str:
    """The report: one table per mesh and resolution, headed by the device; ``options`` are
    bake keywords (``propagation="solid-angle"``, ``composition=...``, ``distance=True``)."""
    shown = ", ".join(f"{k}={v}" for k, v in options.items() if v != getattr(DEFAULTS, k))
    with Context(backend) as ctx:
        out = [f"GL_RENDERER: {ctx.renderer}",
               f"per compute pass, ms summed over each bake's dispatches (glFinish around each), "
               f"median and min of {repeats} hot bakes" + (f"; {shown}" if shown else "")]
        for path in meshes:
            for res in resolutions:
                times = profile(Path(path), res, ctx, repeats, **options)
                out += ["", f"### {Path(path).stem} {res}³", "", table(times)]
        return "\n".join(out)
