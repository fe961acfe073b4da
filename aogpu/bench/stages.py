"""``aogpu bench stages``: median time per bake stage, per mesh and resolution.

Hot path: context and programs warm, one warm-up bake first, then ``repeats`` bakes; each
stage ends with ``glFinish`` and is timed by the wall clock (llvmpipe's timer queries are
meaningless). Cold costs -- context creation and first compilation of each program -- are
measured once in a fresh context and reported apart.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterable, Sequence

from ..bake import STAGES, bake
from ..gl.context import Context
from ..mesh import load_mesh


def _cold_start_here(backend: str | None) -> dict:
    import trimesh  # lazy: a heavy third-party import, only this benchmark's child process needs it

    t0 = time.perf_counter()
    ctx = Context(backend)
    created = time.perf_counter() - t0
    try:
        # llvmpipe compiles at first use, so the first bake's excess over a warm one is the
        # compilation cost (link time included).
        t1 = time.perf_counter()
        bake(trimesh.creation.box(), 8, context=ctx)
        first = time.perf_counter() - t1
        t2 = time.perf_counter()
        bake(trimesh.creation.box(), 8, context=ctx)
        warm = time.perf_counter() - t2
        return {"context": created, "first_bake": first, "warm_bake": warm}
    finally:
        ctx.release()


def cold_start(backend: str | None = None, shader_cache: bool = True) -> dict:
    """Context creation and first-compilation seconds, measured in a fresh process.

    ``shader_cache=False`` disables Mesa's on-disk shader cache, i.e. a first run ever.
    """
    env = dict(os.environ)
    if not shader_cache:
        env["MESA_SHADER_CACHE_DISABLE"] = "true"
    code = ("import json, sys; from aogpu.bench.stages import _cold_start_here; "
            "print(json.dumps(_cold_start_here(sys.argv[1] or None)))")
    r = subprocess.run([sys.executable, "-c", code, backend or ""], capture_output=True, text=True,
                       env=env, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"cold-start probe failed: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def stage_table(meshes: Sequence[Path], resolutions: Iterable[int], repeats: int = 20,
                backend: str | None = None) -> tuple[list[dict], str]:
    """Rows of median stage times (ms) with min and spread of the totals; also GL_RENDERER."""
    ctx = Context(backend)
    rows = []
    try:
        for path in meshes:
            mesh = load_mesh(path)
            for res in resolutions:
                bake(mesh, res, context=ctx)  # warm-up: compiles variants, faults in memory
                runs = [bake(mesh, res, context=ctx).timings for _ in range(repeats)]
                row = {"mesh": mesh.name, "faces": len(mesh.faces), "res": res}
                for stage in STAGES + ("total",):
                    row[stage] = statistics.median(r[stage] for r in runs) * 1e3
                totals = sorted(r["total"] * 1e3 for r in runs)
                row["min"] = totals[0]
                row["spread"] = totals[-1] - totals[0]
                rows.append(row)
        return rows, ctx.renderer
    finally:
        ctx.release()


def format_table(rows: list[dict]) -> str:
    cols = ["mesh", "faces", "res"] + list(STAGES) + ["total", "min", "spread"]
    head = "| " + " | ".join(cols) + " |"
    sep = "|" + "|".join("---" for _ in cols) + "|"
    lines = [head, sep]
    for r in rows:
        cells = [str(r["mesh"]), str(r["faces"]), f"{r['res']}³"]
        cells += [f"{r[c]:.2f}" for c in cols[3:]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(meshes: Sequence[Path], resolutions: Sequence[int], repeats: int, backend: str | None) -> str:
    rows, renderer = stage_table(meshes, resolutions, repeats, backend)
    out = [f"GL_RENDERER: {renderer}"]
    for cache in (False, True):
        cold = cold_start(backend, shader_cache=cache)
        out.append(f"cold start ({'warm' if cache else 'no'} Mesa shader cache): context creation "
                   f"{cold['context'] * 1e3:.1f} ms, first compilation "
                   f"{(cold['first_bake'] - cold['warm_bake']) * 1e3:.1f} ms "
                   f"(first 8³ bake {cold['first_bake'] * 1e3:.1f} ms, second {cold['warm_bake'] * 1e3:.1f} ms)")
    out += [f"hot path: median of {repeats} bakes after one warm-up, ms per stage; min and spread of the total",
            "", format_table(rows)]
    return "\n".join(out)
