"""``aogpu bench stages``: median time per bake stage, per mesh and resolution.

Hot path: context and programs warm, one warm-up bake first, then ``repeats`` bakes; each
stage ends with ``glFinish`` and is timed by the wall clock (llvmpipe's timer queries are
meaningless). Cold costs -- context creation and first compilation of each program -- are
measured once in a fresh context and reported apart.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Sequence

from ..bake import STAGES, bake
from ..gl.context import Context
from ..mesh import load_mesh
from ..options import BakeOptions
from ..voxelize import SETUPS, choose_setup, upload
from .raycast import bake_raycast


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
                backend: str | None = None, propagations: Sequence[str] = ("sweep",)) -> tuple[list[dict], str]:
    """Rows of median stage times (ms) with min and spread of the totals; also GL_RENDERER.

    Each bake starts from the file, so every stage does all its work (``prepare`` loads and
    validates, ``upload`` sets the triangles up); ``total`` is the wall time of the call.
    """
    ctx = Context(backend)
    rows = []
    try:
        for path in meshes:
            mesh = load_mesh(path)
            for res in resolutions:
                for prop in propagations:  # one row per bake(propagation=...)
                    bake(path, res, context=ctx, propagation=prop)  # warm-up: compiles, faults in memory
                    runs = [bake(path, res, context=ctx, propagation=prop).timings for _ in range(repeats)]
                    row = {"mesh": mesh.name, "faces": len(mesh.faces), "res": res, "propagation": prop}
                    for stage in STAGES + ("total",):
                        row[stage] = statistics.median(r[stage] for r in runs) * 1e3
                    totals = sorted(r["total"] * 1e3 for r in runs)
                    row["min"] = totals[0]
                    row["spread"] = totals[-1] - totals[0]
                    rows.append(row)
        return rows, ctx.renderer
    finally:
        ctx.release()


def wall_table(meshes: Sequence[Path], resolution: int, repeats: int, ctx: Context) -> list[dict]:
    """Median wall time (ms) of a whole ``aogpu.bake`` call per kind of input: a path, the
    same ``trimesh.Trimesh`` passed again, a prepared ``aogpu.Mesh``; plus the device part
    (voxelize + sweep + encode + readback) that no host work can remove."""
    import trimesh

    rows = []
    for path in meshes:
        tm = trimesh.load(str(path), process=False)
        prepared = load_mesh(path)
        row = {"mesh": prepared.name, "faces": len(prepared.faces), "res": resolution}
        for kind, source in (("path", path), ("trimesh", tm), ("prepared", prepared)):
            bake(source, resolution, context=ctx)
            walls, device = [], []
            for _ in range(repeats):
                t = time.perf_counter()
                v = bake(source, resolution, context=ctx)
                walls.append(time.perf_counter() - t)
                device.append(sum(v.timings[s] for s in ("voxelize", "sweep", "encode", "readback")))
            row[kind] = statistics.median(walls) * 1e3
            if kind == "prepared":
                row["device"] = statistics.median(device) * 1e3
        rows.append(row)
    return rows


def setup_table(meshes: Sequence[Path], resolutions: Iterable[int], repeats: int, ctx: Context) -> list[dict]:
    """Median wall time (ms, after ``glFinish``) of the columns layout's upload by triangle
    setup (``aogpu.voxelize.SETUPS``): numpy on the host against the compute passes."""
    rows = []
    for path in meshes:
        mesh = load_mesh(path)
        for res in resolutions:
            grid = BakeOptions(resolution=res).grid(mesh)
            row = {"mesh": mesh.name, "faces": len(mesh.faces), "res": res}
            for setup in SETUPS:
                upload(ctx, grid, mesh, "columns", setup=setup).release()  # warm-up: compile
                times = []
                for _ in range(repeats):
                    ctx.gl.finish()
                    t = time.perf_counter()
                    kept = upload(ctx, grid, mesh, "columns", setup=setup)
                    ctx.gl.finish()
                    times.append(time.perf_counter() - t)
                    kept.release()
                row[setup] = statistics.median(times) * 1e3
            rows.append(row)
    return rows


def format_setup_table(rows: list[dict]) -> str:
    lines = ["| mesh | faces | res | " + " | ".join(f"{s} setup" for s in SETUPS) + " | gpu / host |",
             "|---|---|---|" + "---|" * (len(SETUPS) + 1)]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['faces']} | {r['res']}³ | " + " | ".join(f"{r[s]:.2f}" for s in SETUPS)
                     + f" | {r['gpu'] / r['host']:.2f} |")
    return "\n".join(lines)


def format_wall_table(rows: list[dict]) -> str:
    lines = ["| mesh | faces | res | path | trimesh (again) | prepared Mesh | of which device stages |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['faces']} | {r['res']}³ | {r['path']:.2f} | {r['trimesh']:.2f} | "
                     f"{r['prepared']:.2f} | {r['device']:.2f} |")
    return "\n".join(lines)


def _median_run(cmd: Sequence[str], runs: int, env: dict | None = None, fresh_cache: bool = False) -> float:
    """Median wall seconds of a whole process (after one unmeasured run unless ``fresh_cache``:
    then every run gets an empty Mesa shader cache, i.e. a first start ever)."""
    times = []
    for i in range(runs + (0 if fresh_cache else 1)):
        run_env = dict(env or os.environ)
        if fresh_cache:
            run_env["MESA_SHADER_CACHE_DIR"] = tempfile.mkdtemp(prefix="aogpu-mesa-")
        t = time.perf_counter()
        r = subprocess.run(list(cmd), capture_output=True, text=True, env=run_env, timeout=300)
        dt = time.perf_counter() - t
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr.strip().splitlines()[-1:]}")
        if fresh_cache or i > 0:
            times.append(dt)
        if fresh_cache:
            shutil.rmtree(run_env["MESA_SHADER_CACHE_DIR"], ignore_errors=True)
    return statistics.median(times)


def process_table(meshes: Sequence[Path], resolution: int = 32, runs: int = 5) -> list[list[str]]:
    """Whole ``aogpu bake`` processes: one mesh each (warm and empty Mesa shader cache), and
    all ``meshes`` in one batch process; median wall seconds of ``runs``."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="aogpu-bench-") as tmp:
        base = [sys.executable, "-m", "aogpu.cli", "bake"]
        for path in meshes:
            cmd = base + [str(path), "-r", str(resolution), "-o", str(Path(tmp) / "out.npz")]
            warm = _median_run(cmd, runs)
            cold = _median_run(cmd, max(1, runs // 2), fresh_cache=True)
            rows.append([f"`aogpu bake {path.name} -r {resolution} -o out.npz`", f"{warm:.3f}", f"{cold:.3f}"])
        if len(meshes) > 1:
            cmd = base + [str(p) for p in meshes] + ["-r", str(resolution), "-o", str(Path(tmp) / "batch") + "/"]
            warm = _median_run(cmd, runs)
            rows.append([f"batch: `aogpu bake` of the {len(meshes)} meshes -o DIR/ (per mesh: "
                         f"{warm / len(meshes):.3f})", f"{warm:.3f}", "-"])
    return rows


def format_process_table(rows: list[list[str]]) -> str:
    lines = ["| process | warm Mesa shader cache, s | empty shader cache, s |", "|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def format_table(rows: list[dict]) -> str:
    cols = ["mesh", "faces", "res", "propagation"] + list(STAGES) + ["total", "min", "spread"]
    head = "| " + " | ".join(cols) + " |"
    sep = "|" + "|".join("---" for _ in cols) + "|"
    lines = [head, sep]
    for r in rows:
        cells = [str(r["mesh"]), str(r["faces"]), f"{r['res']}³", r.get("propagation", "sweep")]
        cells += [f"{r[c]:.2f}" for c in cols[4:]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def against_raycast(rows: list[dict], meshes: Sequence[Path], rays: int) -> list[dict]:
    """Per mesh and resolution of ``rows``: each propagation's whole bake (the ``total``
    median), its ratio to the sweep's, and one ray-cast bake with ``rays`` rays per cell (the
    issue-11 baseline; Embree on the CPU, one run: it takes seconds)."""
    out = []
    for path in meshes:
        mesh = load_mesh(path)
        for res in sorted({r["res"] for r in rows}):
            mine = {r["propagation"]: r["total"] for r in rows if r["res"] == res and r["mesh"] == mesh.name}
            t0 = time.perf_counter()
            bake_raycast(mesh, res, rays=rays)
            ray_ms = (time.perf_counter() - t0) * 1e3
            out.append({"mesh": mesh.name, "res": res, "bakes": mine, "raycast": ray_ms})
    return out


def format_raycast_table(rows: list[dict], rays: int) -> str:
    props = list(rows[0]["bakes"]) if rows else []
    against_sweep = [p for p in props if p != "sweep"] if "sweep" in props else []
    cols = ["mesh", "res"] + [f"{p}, ms" for p in props] + [f"{p} / sweep" for p in against_sweep]
    cols += [f"raycast-{rays}, ms"] + [f"raycast-{rays} / {p}" for p in props]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        b = r["bakes"]
        cells = [r["mesh"], f"{r['res']}³"] + [f"{b[p]:.1f}" for p in props]
        cells += [f"{b[p] / b['sweep']:.1f}×" for p in against_sweep]
        cells += [f"{r['raycast']:.0f}"] + [f"{r['raycast'] / b[p]:.0f}×" for p in props]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(meshes: Sequence[Path], resolutions: Sequence[int], repeats: int, backend: str | None,
         processes: int = 5, propagations: Sequence[str] = ("sweep",), raycast_rays: int = 0) -> str:
    rows, renderer = stage_table(meshes, resolutions, repeats, backend, propagations)
    ctx = Context(backend)
    try:
        walls = wall_table(meshes, list(resolutions)[0], repeats, ctx)
        setups = setup_table(meshes, resolutions, repeats, ctx)
        default_setup = choose_setup(ctx)
    finally:
        ctx.release()
    out = [f"GL_RENDERER: {renderer}"]
    for cache in (False, True):
        cold = cold_start(backend, shader_cache=cache)
        out.append(f"cold start ({'warm' if cache else 'no'} Mesa shader cache): context creation "
                   f"{cold['context'] * 1e3:.1f} ms, first compilation "
                   f"{(cold['first_bake'] - cold['warm_bake']) * 1e3:.1f} ms "
                   f"(first 8³ bake {cold['first_bake'] * 1e3:.1f} ms, second {cold['warm_bake'] * 1e3:.1f} ms)")
    out += [f"hot path: median of {repeats} bakes after one warm-up, ms per stage; min and spread of the total "
            "(the wall time of the bake() call, from the file)", "", format_table(rows), "",
            f"wall time of aogpu.bake(X, {list(resolutions)[0]}) by input, ms (median of {repeats})", "",
            format_wall_table(walls), "",
            f"triangle setup of the columns layout (upload), ms (median of {repeats}); this device's default: "
            f"{default_setup}", "", format_setup_table(setups)]
    if raycast_rays > 0:
        out += ["", f"whole bakes (the total column above) against one {raycast_rays}-ray ray-cast bake "
                "(Embree, CPU)", "", format_raycast_table(against_raycast(rows, meshes, raycast_rays), raycast_rays)]
    if processes > 0:
        out += ["", f"whole processes, median of {processes}", "",
                format_process_table(process_table(meshes, list(resolutions)[0], processes))]
    return "\n".join(out)
