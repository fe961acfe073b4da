"""``aogpu bench speed``: stage timings, dispatch strategies, scaling and skips.

Hot path: context and programs warm, one warm-up bake, then ``repeats`` bakes per row, each
stage ended by ``glFinish`` and timed by the wall clock (GL timer queries are meaningless on
llvmpipe). Medians are reported with the minimum and the spread (max - min). The native
baseline is the recurrence in plain C on one thread (``native_sweep.c``).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..bake import STAGES, bake
from ..options import BakeOptions
from ..cache import BakeCache
from ..gl.context import Context
from ..grid import Longest
from ..incremental import LiveBake, touched_box
from ..mesh import Mesh, load_mesh
from ..sweep import SWEEP_METHODS, full_box, sweep
from ..voxelize import VOXELIZE_METHODS, occupied_box, read_seeds, upload, voxelize
from .native import native_sweep
from .stages import cold_start, format_process_table, format_wall_table, process_table, wall_table


@dataclass
class Stat:
    median: float
    minimum: float
    spread: float

    @classmethod
    def of(cls, seconds: Sequence[float]) -> "Stat":
        ms = [s * 1e3 for s in seconds]
        return cls(statistics.median(ms), min(ms), max(ms) - min(ms))

    def __str__(self) -> str:
        return f"{self.median:.2f} ({self.minimum:.2f}, ±{self.spread:.2f})"


def _repeat(fn: Callable[[], float], repeats: int) -> Stat:
    fn()  # warm-up
    return Stat.of([fn() for _ in range(repeats)])


def _table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    """Least-squares exponent of y ~ x^p."""
    lx, ly = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    return float(np.polyfit(lx, ly, 1)[0])


def subdivided(mesh: Mesh, times: int) -> Mesh:
    """The mesh split 4:1 ``times`` times (same shape, 4^times as many triangles)."""
    v, f = mesh.vertices, mesh.faces
    for _ in range(times):
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        n = len(v)
        mids = np.concatenate([(v[a] + v[b]) / 2, (v[b] + v[c]) / 2, (v[c] + v[a]) / 2])
        ab, bc, ca = n + np.arange(len(f)), n + len(f) + np.arange(len(f)), n + 2 * len(f) + np.arange(len(f))
        v = np.concatenate([v, mids])
        f = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                            np.stack([ab, bc, ca], 1)])
    return load_mesh((v, f))


def _sweep_time(ctx: Context, mesh: Mesh, res: int, method: str, skip: bool, repeats: int) -> Stat:
    grid = BakeOptions(resolution=res).grid(mesh)
    up = upload(ctx, grid, mesh, "columns")
    cov = voxelize(ctx, grid, up)
    box = occupied_box(grid, mesh) if skip else full_box(grid)

    def once() -> float:
        t = time.perf_counter()
        sweep(ctx, grid, cov.seeds, occupied=box, method=method, reuse=True)  # as bake() runs it
        ctx.gl.finish()
        return time.perf_counter() - t

    try:
        return _repeat(once, repeats)
    finally:
        up.release()
        cov.release()


def _incremental_row(ctx: Context, mesh: Mesh, res: int, repeats: int) -> list[str]:
    """Full bake against an incremental re-bake after an edit touching about 1% of the cells."""
    live = LiveBake(mesh, res, context=ctx)
    center = mesh.vertices[len(mesh.vertices) // 3]
    dist = np.linalg.norm(mesh.vertices - center, axis=1)
    target = 0.01 * np.prod(live.grid.resolution)
    radius = 0.02
    while True:  # grow the edited patch until its touched box is about 1% of the grid
        near = dist < radius
        faces = mesh.faces[near[mesh.faces].any(axis=1)]
        box = touched_box(live.grid, mesh.vertices, faces)
        if np.prod(box[1] - box[0] + 1) >= target or radius > 10:
            break
        radius *= 1.2
    shift = 0.25 * live.grid.cell_size
    edits = [mesh.vertices + np.where(near[:, None], shift, 0.0), mesh.vertices]
    state = {"i": 0}

    def incremental() -> float:
        state["i"] ^= 1
        t = time.perf_counter()
        live.update(edits[state["i"]])
        ctx.gl.finish()
        return time.perf_counter() - t

    inc = _repeat(incremental, repeats)
    dirty = live.timings.get("dirty_cells", 0.0) / np.prod(live.grid.resolution)
    full = _repeat(lambda: bake((edits[0], mesh.faces), res, bounds=live.grid.bounds, context=ctx).timings["total"],
                   repeats)
    live.release()
    return [f"incremental re-bake, {mesh.name} {res}³, edit touching {dirty:.1%} of the cells", str(full), str(inc),
            f"{full.median / inc.median:.2f}×"]


def run(meshes: Sequence[Path], resolutions: Sequence[int], repeats: int, scaling_mesh: Optional[Path],
        subdivisions: int, backend: Optional[str], progress: bool = True, process_runs: int = 5) -> str:
    """All tables as Markdown text."""
    from tqdm import tqdm  # lazy: optional third-party (the bench extra)

    ctx = Context(backend)
    out = [f"GL_RENDERER: {ctx.renderer}", f"hot path, ms: median (min, ±spread) of {repeats} runs after a warm-up", ""]
    loaded = [load_mesh(p) for p in meshes]
    bar = tqdm(total=len(loaded) * len(resolutions) * 2 + len(resolutions) * 5 + subdivisions + 8,
               disable=not progress, desc="bench speed", leave=False)
    try:
        # 1. Stages, with the device's default methods.
        rows = []
        per_mesh_totals: dict[str, list[float]] = {}
        for path, mesh in zip(meshes, loaded):
            for res in resolutions:
                # From the file: every stage does all its work; total is the call's wall time.
                bake(path, res, context=ctx)
                runs = [bake(path, res, context=ctx).timings for _ in range(repeats)]
                stats = [Stat.of([r[s] for r in runs]) for s in STAGES + ("total",)]
                rows.append([mesh.name, len(mesh.faces), f"{res}³"] + [f"{s.median:.2f}" for s in stats[:-1]]
                            + [str(stats[-1])])
                # The fit below is of the bake's own work: the stages after prepare (the file
                # load is the same at every resolution and would flatten the exponent).
                work = Stat.of([sum(r[s] for s in STAGES if s != "prepare") for r in runs])
                per_mesh_totals.setdefault(mesh.name, []).append(work.median)
                bar.update(2)
        v = bake(loaded[0], resolutions[0], context=ctx)
        out += [f"### Stages (voxelize: {v.settings['voxelize_method']}, sweep: {v.settings['sweep_method']})", "",
                _table(["mesh", "faces", "res"] + list(STAGES) + ["total"], rows), ""]

        # 1b. What a user waits for: the whole bake() call by kind of input, and whole processes.
        res = 32 if 32 in resolutions else resolutions[0]
        out += [f"### Wall time of aogpu.bake(X, {res}) by input (ms)", "",
                format_wall_table(wall_table(meshes, res, repeats, ctx)), ""]
        out += [f"### Whole processes, median of {process_runs}", "",
                format_process_table(process_table(meshes, res, process_runs)), ""]
        bar.update(2)

        # 2. Sweep layouts and skipping against the native single-thread C sweep.
        native = native_sweep()
        ref_mesh = loaded[-1]
        rows = []
        for res in resolutions:
            cells = {}
            for method in SWEEP_METHODS:
                for skip in (False, True):
                    cells[(method, skip)] = _sweep_time(ctx, ref_mesh, res, method, skip, repeats)
                    bar.update(1)
            if native is not None:
                grid = BakeOptions(resolution=res).grid(ref_mesh)
                up = upload(ctx, grid, ref_mesh, "columns")
                cov = voxelize(ctx, grid, up)
                seeds = read_seeds(grid, cov)
                up.release()
                cov.release()

                def once() -> float:
                    t = time.perf_counter()
                    native(seeds)
                    return time.perf_counter() - t
                nat = _repeat(once, repeats)
                best = min(c.median for c in cells.values())
                native_cells = [str(nat), f"{best / nat.median:.2f}"]
            else:
                native_cells = ["no C compiler", "-"]
            bar.update(1)
            rows.append([f"{res}³"] + [str(cells[(m, s)]) for m in SWEEP_METHODS for s in (False, True)] + native_cells)
        out += [f"### Sweep layouts on {ref_mesh.name} (skip = cells upstream of the occupied box not computed)", "",
                _table(["res"] + [f"{m}{' +skip' if s else ''}" for m in SWEEP_METHODS for s in (False, True)]
                       + ["native C, 1 thread", "best / native"], rows), ""]

        # 3. Voxelisation methods.
        rows = []
        for mesh in loaded:
            for res in resolutions[:2]:
                row = [mesh.name, len(mesh.faces), f"{res}³"]
                for method in VOXELIZE_METHODS:
                    # Arrays, not the Mesh: a prepared Mesh keeps its upload, and this times it.
                    arrays = (mesh.vertices, mesh.faces)
                    runs = [bake(arrays, res, voxelize_method=method, context=ctx).timings
                            for _ in range(repeats + 1)][1:]
                    row.append(str(Stat.of([r["upload"] + r["voxelize"] for r in runs])))
                rows.append(row)
        bar.update(2)
        out += ["### Voxelisation methods (upload + voxelize)", "",
                _table(["mesh", "faces", "res"] + list(VOXELIZE_METHODS), rows), ""]

        # 4. Scaling: exponent of the total time against cells and against triangles.
        rows = [[name, f"{_slope([r ** 3 for r in resolutions], totals):.2f}"]
                for name, totals in per_mesh_totals.items() if len(totals) > 1]
        out += ["### Exponent of the bake's time (stages after prepare) against cell count "
                "(fit over the resolutions above)", "",
                _table(["mesh", "exponent"], rows), ""]
        if scaling_mesh is not None:
            base = load_mesh(scaling_mesh)
            faces, totals, rows = [], [], []
            for k in range(subdivisions + 1):
                m = subdivided(base, k)
                runs = [bake((m.vertices, m.faces), 32, context=ctx).timings for _ in range(max(3, repeats // 4) + 1)][1:]
                s = Stat.of([sum(r[st] for st in STAGES if st != "prepare") for r in runs])  # as the fit above
                faces.append(len(m.faces))
                totals.append(s.median)
                rows.append([len(m.faces), str(s), f"{statistics.median(r['upload'] for r in runs) * 1e3:.2f}",
                             f"{statistics.median(r['voxelize'] for r in runs) * 1e3:.2f}"])
                bar.update(1)
            exponent = f"; exponent {_slope(faces, totals):.2f}" if len(faces) > 1 else ""
            out += [f"### Triangle scaling at 32³ ({base.name} split 4:1 repeatedly){exponent}", "",
                    _table(["faces", "stages after prepare", "upload", "voxelize"], rows), ""]

        # 5. Skips on scenes that have the opportunity, and the cost where they don't.
        rows = []
        spot = loaded[0]
        far = [spot.bounds[0] - 2 * (spot.bounds[1] - spot.bounds[0]), spot.bounds[1]]
        for label, kwargs in (("default grown box", {}), ("box with empty space", {"bounds": far})):
            on = _repeat(lambda: bake(spot, 64, skip_empty=True, context=ctx, **kwargs).timings["total"], repeats)
            off = _repeat(lambda: bake(spot, 64, skip_empty=False, context=ctx, **kwargs).timings["total"], repeats)
            rows.append([f"occupied-box skip, {spot.name} 64³, {label}", str(off), str(on),
                         f"{off.median / on.median:.2f}×"])
        bar.update(2)
        import trimesh  # lazy: a heavy third-party import

        plate = load_mesh(trimesh.creation.box(extents=(4.0, 0.05, 4.0)))
        cube = _repeat(lambda: bake(plate, 64, context=ctx).timings["total"], repeats)
        tight = _repeat(lambda: bake(plate, Longest(64), context=ctx).timings["total"], repeats)
        res = bake(plate, Longest(64), context=ctx).resolution
        rows.append([f"tight grid, 4×0.05×4 plate: 64³ vs {res[0]}×{res[1]}×{res[2]}", str(cube), str(tight),
                     f"{cube.median / tight.median:.2f}×"])
        cache = BakeCache()
        miss = _repeat(lambda: bake(spot, 32, context=ctx).timings["total"], repeats)
        bake(spot, 32, cache=cache, context=ctx)

        def hit() -> float:
            t = time.perf_counter()
            bake(spot, 32, cache=cache, context=ctx)
            return time.perf_counter() - t
        hits = _repeat(hit, repeats)
        rows.append([f"cache, unchanged {spot.name} 32³ (hit includes validation and key)", str(miss), str(hits),
                     f"{miss.median / hits.median:.0f}×"])
        bar.update(2)
        rows.append(_incremental_row(ctx, spot, 64, repeats))
        out += ["### Skips", "", _table(["scene", "without", "with", "gain"], rows), ""]

        # 6. Cold start, in fresh processes.
        for shader_cache in (False, True):
            cold = cold_start(backend, shader_cache=shader_cache)
            out.append(f"cold start ({'warm' if shader_cache else 'no'} Mesa shader cache): context "
                       f"{cold['context'] * 1e3:.1f} ms, first compilation "
                       f"{(cold['first_bake'] - cold['warm_bake']) * 1e3:.1f} ms")
            bar.update(1)
    finally:
        bar.close()
        ctx.release()
    return "\n".join(out)


def default_meshes(shared: Path) -> list[Path]:
    names = ["spot", "plant2", "teapot", "fandisk", "stanford-bunny"]
    return [shared / f"{n}.obj" for n in names]


def quick_meshes(shared: Path) -> list[Path]:
    return [shared / "spot.obj", shared / "stanford-bunny.obj"]
