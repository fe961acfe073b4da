"""``aogpu bench accuracy``: run time against error, per mesh, resolution and method.

Every method makes an :class:`~aogpu.volume.AOVolume` on the same grid and is judged by the
same evaluation against the same ray-traced ground truth (:mod:`aogpu.groundtruth`), so the
numbers differ only by how the volume was made (and, for evaluation variants, read).
"""

from __future__ import annotations

import csv
import inspect
import io
import json
import math
import platform
import statistics
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from .. import evaluate
from ..atomic import atomic_path
from ..bake import bake
from ..errors import AogpuError, GridError, MeshError
from ..groundtruth import MESH_UP, RECEIVER_CLASSES, GroundTruthSet, ground_truth, under_model
from ..mesh import Mesh, load_mesh
from ..reference.bake import bake as reference_bake
from ..volume import AOVolume
from .raycast import bake_raycast

Evaluator = Callable[..., np.ndarray]  # (volume, points (N, 3), normals (N, 3), offset) -> (N,)


def _evaluator(form_factor: Optional[str]) -> Evaluator:
    """Evaluate with ``aogpu.evaluate.volume_occlusion``; the lookup offset is passed separately."""
    params = inspect.signature(evaluate.volume_occlusion).parameters

    def run(volume: AOVolume, points: np.ndarray, normals: np.ndarray, offset: float = 0.0) -> np.ndarray:
        kwargs = {}
        if form_factor is not None:
            kwargs["form_factor"] = form_factor
        if "normal_offset_texels" in params:
            # The library moves lookups along the normal itself: make it exactly the named offset.
            kwargs["normal_offset_texels"] = offset
        else:
            points = offset_points(volume, points, normals, offset)
        return evaluate.volume_occlusion(volume.data, volume.bounds, points, normals, **kwargs)

    return run


def offset_points(volume: AOVolume, points: np.ndarray, normals: np.ndarray, cells: float) -> np.ndarray:
    """Receivers moved ``cells`` mean cell sizes along their normals before the lookup.

    What an engine does by adding ``cells * cellSize * n`` to the lookup position: trilinear
    weights then stop reaching into cells behind the surface the receiver sits on.
    """
    if cells == 0.0:
        return points
    return points + cells * float(np.mean(volume.grid.cell_size)) * normals


def evaluations() -> dict[str, Evaluator]:
    """Evaluation modes of this checkout: ``exact``, plus every other form factor
    ``aogpu.evaluate.FORM_FACTORS`` names (the renderer's approximations), when it has them.
    Sweep methods run once per mode; the bake is shared."""
    params = inspect.signature(evaluate.volume_occlusion).parameters
    if "form_factor" not in params:
        return {"exact": _evaluator(None)}
    names = tuple(getattr(evaluate, "FORM_FACTORS", ("exact",)))
    return {name: _evaluator(name) for name in ("exact",) + tuple(n for n in names if n != "exact")}


@dataclass(frozen=True)
class Method:
    """One way to make and read a volume. ``family`` is ``sweep`` (GPU), ``raycast`` (Embree)
    or ``reference`` (a numpy-only prototype, :func:`aogpu.reference.bake`)."""

    name: str
    family: str
    params: dict = field(default_factory=dict, hash=False)
    evaluation: str = "exact"
    offset: float = 0.0  # receiver offset along the normal at lookup, in cells

    @property
    def label(self) -> str:
        label = self.name if self.evaluation == "exact" else f"{self.name}+{self.evaluation}"
        return label + (f"@n{self.offset:g}" if self.offset else "")

    def with_(self, **changes) -> "Method":
        return replace(self, **changes)


def sweep_variants() -> list[Method]:
    """The GPU sweep's variants: combine x one/two-sided seeds x own seed kept/left out."""
    out = []
    for combine in ("willmott", "average", "max", "blend", "scaled"):
        for two_sided in (False, True):
            for exclude_self in (False, True):
                name = combine + ("-2s" if two_sided else "") + ("-xself" if exclude_self else "")
                out.append(Method(name, "sweep", {"combine": combine, "two_sided": two_sided,
                                                  "exclude_self": exclude_self}))
    return out


def raycast_methods(rays: Sequence[int] = (16, 64, 256), front_only: bool = False) -> list[Method]:
    """Ray-cast bakes; ``front_only`` names them ``raycast-front-R`` (see ``bake_raycast``)."""
    tag = "raycast-front" if front_only else "raycast"
    return [Method(f"{tag}-{r}", "raycast", {"rays": r, "front_only": front_only}) for r in rays]


#: The method ``aogpu.bake`` uses with its default arguments.
DEFAULT_METHOD = "scaled-xself"

#: The ray-cast baseline at its best fixed lookup offset (see BENCHMARKS.md).
STRONG_BASELINE = "raycast-64@n1"


#: The solid-angle propagation (``bake(propagation="solid-angle")``, :mod:`aogpu.propagate`).
SOLID_ANGLE = Method("solid-angle", "sweep", {"propagation": "solid-angle"})
#: The same with its levels composed near to far by visibility, on the GPU
#: (``composition="visibility-finer"``; the numpy prototype of the same is
#: ``solid-angle-visibility-finer`` in :data:`PROTOTYPES`).
SOLID_ANGLE_VISIBILITY = Method("solid-angle+visibility-finer", "sweep",
                                {"propagation": "solid-angle", "composition": "visibility-finer"})
#: The same with each cell's own surface exact, on the GPU (``composition="visibility-finer-own"``;
#: the numpy mirror is ``solid-angle-visibility-finer-own`` in :data:`PROTOTYPES`).
SOLID_ANGLE_OWN = Method("solid-angle+visibility-finer-own", "sweep",
                         {"propagation": "solid-angle", "composition": "visibility-finer-own"})

#: Numpy-only prototypes, run only when asked for by name (``--methods``): the solid-angle
#: propagation with the per-axis summary the GPU baked before stop 25 (``summary="axes"``,
#: :func:`aogpu.reference.propagate.area_seeds`), with the levels composed by distance zone
#: (``composition="zones"``, :func:`aogpu.reference.propagate.propagate`), and both; and the
#: zones composed near to far by visibility, at the volume's cells, one grid finer than the
#: GPU's or on the GPU's receiver grids (:mod:`aogpu.reference.propagate_visibility`), and the
#: finer layout with each cell's own surface exact (:mod:`aogpu.reference.own_cell`).
PROTOTYPES = [Method("solid-angle-axes", "reference", {"propagation": "solid-angle", "summary": "axes"}),
              Method("solid-angle-zones", "reference", {"propagation": "solid-angle", "composition": "zones"}),
              Method("solid-angle-axes-zones", "reference",
                     {"propagation": "solid-angle", "summary": "axes", "composition": "zones"}),
              Method("solid-angle-visibility", "reference",
                     {"propagation": "solid-angle", "composition": "visibility"}),
              Method("solid-angle-visibility-finer", "reference",
                     {"propagation": "solid-angle", "composition": "visibility-finer"}),
              Method("solid-angle-visibility-levels", "reference",
                     {"propagation": "solid-angle", "composition": "visibility-levels"}),
              Method("solid-angle-visibility-finer-own", "reference",
                     {"propagation": "solid-angle", "composition": "visibility-finer-own"})]

#: A plate-test parameter (:func:`run_plate`) that sends the bake to the numpy reference
#: (:func:`aogpu.reference.bake`): a :data:`PROTOTYPES` method's (:func:`plate_params`).
NUMPY = "numpy"


def plate_params(method: Method) -> dict:
    """``method``'s parameters for :func:`run_plate`: a numpy method's marked :data:`NUMPY`."""
    return {**method.params, NUMPY: True} if method.family == "reference" else dict(method.params)

#: Methods of the plate test (:mod:`aogpu.bench.plate`), by label: the default, Willmott's
#: published sweep and the solid-angle propagation with each of its compositions.
PLATE_METHODS = {DEFAULT_METHOD: {}, "willmott": {"combine": "willmott", "exclude_self": False},
                 SOLID_ANGLE.name: plate_params(SOLID_ANGLE),
                 SOLID_ANGLE_VISIBILITY.name: plate_params(SOLID_ANGLE_VISIBILITY),
                 SOLID_ANGLE_OWN.name: plate_params(SOLID_ANGLE_OWN)}


def default_methods(quick: bool = False) -> list[Method]:
    if quick:
        sweeps = [m for m in sweep_variants() if m.name in ("willmott", "willmott-xself", DEFAULT_METHOD)]
        methods = (list(dict.fromkeys(sweeps)) + [SOLID_ANGLE, SOLID_ANGLE_VISIBILITY, SOLID_ANGLE_OWN]
                   + raycast_methods((16,)))
    else:
        methods = (sweep_variants() + [SOLID_ANGLE, SOLID_ANGLE_VISIBILITY, SOLID_ANGLE_OWN] + raycast_methods()
                   + raycast_methods(front_only=True))
        # The lookup offset along the normal, for the published sweep and every baseline.
        methods += [m.with_(offset=off) for off in (0.5, 1.0) for m in methods
                    if m.family == "raycast" or m.name in ("willmott", "willmott-xself", "average", "blend-xself",
                                                           DEFAULT_METHOD, SOLID_ANGLE.name,
                                                           SOLID_ANGLE_VISIBILITY.name, SOLID_ANGLE_OWN.name)]
    extra = []
    for mode in evaluations():
        if mode != "exact":
            extra += [m.with_(evaluation=mode) for m in methods if m.family == "sweep"]
    return methods + extra


def select_methods(methods: Sequence[Method], labels: Optional[Sequence[str]]) -> list[Method]:
    """The ``methods`` and :data:`PROTOTYPES` (with their lookup offsets) whose labels are in
    ``labels``, in that order; all of ``methods`` when ``labels`` is None."""
    if labels is None:
        return list(methods)
    offered = list(methods) + PROTOTYPES + [m.with_(offset=off) for off in (0.5, 1.0) for m in PROTOTYPES]
    by_label = {m.label: m for m in offered}
    unknown = [lab for lab in labels if lab not in by_label]
    if unknown:
        raise GridError(f"unknown method {', '.join(map(repr, unknown))}; known: {', '.join(by_label)}")
    return [by_label[lab] for lab in dict.fromkeys(labels)]


def find_meshes(folder: Path, names: Optional[Sequence[str]] = None) -> list[Path]:
    """The ``.obj`` files of ``folder`` (sorted), or the named ones; raises if none."""
    if not folder.is_dir():
        raise MeshError(f"mesh folder not found: {folder}; pass --meshes DIR")
    if names:
        paths = [folder / (n if n.endswith(".obj") else n + ".obj") for n in names]
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise MeshError(f"mesh not found: {', '.join(missing)}")
        return paths
    paths = sorted(folder.glob("*.obj"))
    if not paths:
        raise MeshError(f"no .obj meshes in {folder}")
    return paths


def errors(estimate: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """RMSE, mean bias (estimate - truth) and 95th-percentile absolute error."""
    e = np.asarray(estimate, np.float64) - np.asarray(truth, np.float64)
    return {"rmse": float(np.sqrt(np.mean(e * e))), "bias": float(np.mean(e)),
            "p95": float(np.percentile(np.abs(e), 95))}


#: The ground receivers split by :func:`aogpu.groundtruth.under_model`: under the model's
#: footprint (hidden from above where the model rests on the ground) or in the open.
GROUND_PARTS = ("under", "open")


def ground_split(estimate: np.ndarray, truth: np.ndarray, under: np.ndarray) -> dict[str, float]:
    """The ground class's share under the model and each part's RMSE and bias (NaN for an
    empty part), as ``ground_under_share`` and ``ground_{part}_{rmse,bias}``."""
    e = np.asarray(estimate, np.float64) - np.asarray(truth, np.float64)
    out = {"ground_under_share": float(np.mean(under))}
    for part, sel in zip(GROUND_PARTS, (under, ~under)):
        out[f"ground_{part}_rmse"] = float(np.sqrt(np.mean(e[sel] ** 2))) if sel.any() else math.nan
        out[f"ground_{part}_bias"] = float(np.mean(e[sel])) if sel.any() else math.nan
    return out


@dataclass
class Settings:
    resolutions: Sequence[int] = (16, 32, 64)
    receivers: int = 1000
    rays: int = 512
    repeats: int = 5          # timed GPU bakes per cell of the table (median reported)
    raycast_repeats: int = 1  # ray-cast bakes take seconds; one timed run each
    seed: int = 0


def _time_sweep(ctx, mesh: Mesh, res: int, params: dict, repeats: int) -> tuple[AOVolume, float]:
    vol = bake(mesh, res, context=ctx, **params)  # first run compiles the shaders: not timed
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        vol = bake(mesh, res, context=ctx, **params)
        times.append(time.perf_counter() - t0)
    return vol, statistics.median(times)


def _time_raycast(mesh: Mesh, res: int, params: dict, repeats: int) -> tuple[AOVolume, float]:
    times = []
    vol = None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        vol = bake_raycast(mesh, res, **params)
        times.append(time.perf_counter() - t0)
    return vol, statistics.median(times)


def _time_reference(mesh: Mesh, res: int, params: dict) -> tuple[AOVolume, float]:
    t0 = time.perf_counter()
    vol = reference_bake(mesh, res, **params)
    return vol, time.perf_counter() - t0


def run(mesh_paths: Sequence[Path], methods: Sequence[Method], settings: Settings, ctx,
        progress: bool = True, ups: Optional[dict] = None) -> tuple[list[dict], dict]:
    """Bake, evaluate and score every (mesh, resolution, method); returns (rows, info)."""
    from tqdm import tqdm  # lazy: optional third-party (the bench extra)

    modes = evaluations()
    meshes = [load_mesh(p) for p in mesh_paths]
    bakes = [(m, r, meth) for m in meshes for r in settings.resolutions for meth in methods]
    bar = tqdm(total=len(meshes) + len(bakes), disable=not progress, unit="step", leave=False,
               desc="ground truth")
    truths: dict[str, GroundTruthSet] = {}
    under: dict[str, np.ndarray] = {}
    for m in meshes:
        up = (ups or {}).get(m.name) or MESH_UP.get(m.name)
        if up is None:
            raise MeshError(f"{m.name}: no up axis known for its ground plane; give one with --up {m.name}=+y")
        truths[m.name] = ground_truth(m, up, settings.receivers, settings.rays, settings.seed)
        ground = truths[m.name].classes["ground"]
        under[m.name] = under_model(m, ground.points, ground.normals)
        bar.update(1)
    rows = []
    volumes: dict[tuple, tuple[AOVolume, float]] = {}
    for m, res, meth in bakes:
        bar.set_description(f"{m.name} {res}^3 {meth.label}")
        key = (m.name, res, meth.name)  # evaluation variants reuse the bake
        if key not in volumes:
            if meth.family == "sweep":
                volumes[key] = _time_sweep(ctx, m, res, meth.params, settings.repeats)
            elif meth.family == "reference":
                volumes[key] = _time_reference(m, res, meth.params)
            else:
                volumes[key] = _time_raycast(m, res, meth.params, settings.raycast_repeats)
        vol, seconds = volumes[key]
        row = {"mesh": m.name, "resolution": res, "method": meth.label, "family": meth.family,
               "time_ms": seconds * 1e3,
               "device": _device(meth.family, ctx)}
        rmses = []
        for c in RECEIVER_CLASSES:
            gt = truths[m.name].classes[c]
            est = modes[meth.evaluation](vol, gt.points, gt.normals, meth.offset)
            for k, v in errors(est, gt.ao).items():
                row[f"{c}_{k}"] = v
            if c == "ground":
                row.update(ground_split(est, gt.ao, under[m.name]))
            rmses.append(row[f"{c}_rmse"])
        row["mean_rmse"] = float(np.mean(rmses))
        rows.append(row)
        bar.update(1)
    bar.close()
    info = {"renderer": ctx.renderer, "truth": {k: {"cached": t.cached, "seconds": t.seconds, "key": t.key,
                                                    "noise": {c: float(np.sqrt(np.mean(g.stderr ** 2)))
                                                              for c, g in t.classes.items()}}
                                                for k, t in truths.items()},
            "evaluations": list(modes)}
    return rows, info


def _device(family: str, ctx) -> str:
    cpu = platform.processor() or platform.machine()
    return {"sweep": ctx.renderer, "raycast": f"Embree (CPU, {cpu})", "reference": f"numpy (CPU, {cpu})"}[family]


# -- reports --------------------------------------------------------------------------------
COLUMNS = ["mesh", "resolution", "method", "family", "time_ms"] + [
    f"{c}_{k}" for c in RECEIVER_CLASSES for k in ("rmse", "bias", "p95")] + ["mean_rmse", "device"] + [
    "ground_under_share"] + [f"ground_{p}_{k}" for p in GROUND_PARTS for k in ("rmse", "bias")]


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in COLUMNS})
    return buf.getvalue()


def summary(rows: list[dict]) -> list[dict]:
    """Per (method, resolution): mean RMSE over meshes and median time."""
    out = []
    keys = list(dict.fromkeys((r["method"], r["resolution"]) for r in rows))
    for meth, res in keys:
        sel = [r for r in rows if r["method"] == meth and r["resolution"] == res]
        out.append({"method": meth, "resolution": res, "family": sel[0]["family"],
                    "time_ms": statistics.median(r["time_ms"] for r in sel),
                    "mean_rmse": float(np.mean([r["mean_rmse"] for r in sel])),
                    **{f"{c}_rmse": float(np.mean([r[f"{c}_rmse"] for r in sel])) for c in RECEIVER_CLASSES}})
    return out


def goal_check(rows: list[dict], method: str, baseline: str = "raycast-64", res: int = 32) -> list[dict]:
    """Per mesh at ``res``: ``method`` vs ``baseline`` mean RMSE and speed-up, and 64 vs 32."""
    out = []
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        get = {(r["method"], r["resolution"]): r for r in rows if r["mesh"] == mesh}
        a, b = get.get((method, res)), get.get((baseline, res))
        if a is None or b is None:
            continue
        hi = get.get((method, 64))
        out.append({"mesh": mesh, "rmse": a["mean_rmse"], "baseline_rmse": b["mean_rmse"],
                    "speedup": b["time_ms"] / a["time_ms"], "rmse_64": hi["mean_rmse"] if hi else math.nan})
    return out


def to_markdown(rows: list[dict], info: dict, default: str = DEFAULT_METHOD) -> str:
    lines = [f"GPU methods timed on `{info['renderer']}`; ray-cast bakes on the CPU through Embree. "
             "Times are median wall-clock ms of a whole bake (upload to readback / BVH build to "
             "encode). Errors are of the AO term against ray-traced ground truth; `mean` is the mean "
             "of the three receiver classes' RMSE.", ""]
    noise = ", ".join(f"{k}: " + "/".join(f"{v:.4f}" for v in t["noise"].values()) for k, t in info["truth"].items())
    lines += [f"Ground-truth noise (RMS standard error, ground/surface/air): {noise}.", ""]
    lines += ["### Summary (mean over meshes)", "",
              "| method | res | ms (median over meshes) | ground RMSE | surface RMSE | air RMSE | mean RMSE |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for s in summary(rows):
        name = f"**{s['method']}**" if s["method"] == default else s["method"]
        lines.append(f"| {name} | {s['resolution']} | {s['time_ms']:.1f} | {s['ground_rmse']:.4f} | "
                     f"{s['surface_rmse']:.4f} | {s['air_rmse']:.4f} | {s['mean_rmse']:.4f} |")
    goal = goal_check(rows, default)
    if goal:
        strong = {g["mesh"]: g for g in goal_check(rows, default, baseline=STRONG_BASELINE)}
        lines += ["", f"### Goal check: `{default}` at 32³ against the R = 64 ray-cast bake at 32³", "",
                  "`raycast-64` is read with the same lookup as the sweep; `raycast-64@n1` with the lookup "
                  "moved one cell along the normal, the fixed offset that suits ray-cast volumes best.", "",
                  "| mesh | mean RMSE | raycast-64 | speed-up | raycast-64@n1 | speed-up | mean RMSE at 64³ |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for g in goal:
            st = strong.get(g["mesh"])
            extra = f"{st['baseline_rmse']:.4f} | {st['speedup']:.0f}x" if st else "– | –"
            lines.append(f"| {g['mesh']} | {g['rmse']:.4f} | {g['baseline_rmse']:.4f} | {g['speedup']:.0f}x | "
                         f"{extra} | {g['rmse_64']:.4f} |")
    lines += ["", "### Ground receivers under the model and in the open", "",
              "`under`: a ray straight up from the receiver hits the model (where the model rests on "
              "the ground, no camera above it sees these points); `open`: the rest.", "",
              "| mesh | res | method | share under | under RMSE / bias | open RMSE / bias | ground RMSE |",
              "|---|---:|---|---:|---|---|---:|"]
    for r in rows:
        parts = " | ".join(f"{r[f'ground_{p}_rmse']:.4f} / {r[f'ground_{p}_bias']:+.4f}" for p in GROUND_PARTS)
        lines.append(f"| {r['mesh']} | {r['resolution']} | {r['method']} | {r['ground_under_share']:.3f} | "
                     f"{parts} | {r['ground_rmse']:.4f} |")
    lines += ["", "### All results", "",
              "| mesh | res | method | ms | " + " | ".join(f"{c} RMSE / bias / p95" for c in RECEIVER_CLASSES)
              + " | mean RMSE |", "|---|---:|---|---:|" + "---|" * len(RECEIVER_CLASSES) + "---:|"]
    for r in rows:
        cells = " | ".join(f"{r[c + '_rmse']:.4f} / {r[c + '_bias']:+.4f} / {r[c + '_p95']:.3f}"
                           for c in RECEIVER_CLASSES)
        lines.append(f"| {r['mesh']} | {r['resolution']} | {r['method']} | {r['time_ms']:.1f} | {cells} | "
                     f"{r['mean_rmse']:.4f} |")
    return "\n".join(lines) + "\n"


#: Curves drawn in the plot (all methods stay in the tables); None draws every method.
PLOT_METHODS: Optional[tuple[str, ...]] = (
    "willmott", "willmott-xself", "willmott-2s-xself", "average", "average-xself", "max", "blend",
    "blend-xself", "scaled", "scaled-xself", "scaled-xself@n0.5",
    "willmott@n0.5", "raycast-16", "raycast-64", "raycast-256", "raycast-16@n1", "raycast-64@n1",
    "raycast-256@n1", "raycast-front-64", "solid-angle", "solid-angle+visibility-finer",
    "solid-angle+visibility-finer-own",
)


def plot(rows: list[dict], path: Path, renderer: str, y_max: float = 0.3) -> None:
    """Mean RMSE against time (log axis), one curve per method through its resolutions."""
    import matplotlib  # lazy: heavy optional third-party (the bench extra)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    panels = [("mean over meshes", summary(rows))] + [(m, [r for r in rows if r["mesh"] == m]) for m in meshes]
    cols = 3
    nrows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5.0 * cols + 2.6, 4.0 * nrows), squeeze=False)
    methods = [m for m in dict.fromkeys(r["method"] for r in rows)
               if PLOT_METHODS is None or m in PLOT_METHODS or m == DEFAULT_METHOD]
    cmap = plt.get_cmap("tab20")
    clipped = set()
    for ax, (title, data) in zip(axes.ravel(), panels):
        for i, meth in enumerate(methods):
            pts = sorted((r["resolution"], r["time_ms"], r["mean_rmse"]) for r in data if r["method"] == meth)
            if not pts:
                continue
            if min(p[2] for p in pts) > y_max:
                clipped.add(meth)
            ray = meth.startswith("raycast")
            ax.plot([p[1] for p in pts], [p[2] for p in pts], marker="s" if ray else "o",
                    linestyle="--" if ray else "-", color=cmap(i % 20),
                    linewidth=2.6 if meth == DEFAULT_METHOD else 1.3, label=meth)
            for res, t, e in pts:
                if e <= y_max:
                    ax.annotate(str(res), (t, e), fontsize=6, xytext=(2, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_ylim(0.0, y_max)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("bake time (ms, log)")
        ax.set_ylabel("mean RMSE of AO (3 receiver classes)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8, title="method (points: 16/32/64³)")
    note = f"; above {y_max}: {', '.join(sorted(clipped))}" if clipped else ""
    fig.suptitle(f"aogpu: error against bake time (sweeps on {renderer}; ray casts: Embree on the CPU{note})",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 2.6 / (5.0 * cols + 2.6), 0.96))
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def run_plate(ctx, resolutions: Sequence[int], methods: Optional[dict] = None, phases: int = 1) -> list[dict]:
    """The plate test (:mod:`aogpu.bench.plate`) for ``methods`` (default :data:`PLATE_METHODS`),
    on ``phases`` grid phases (:func:`~aogpu.bench.plate.plate_rows`)."""
    from ..bake import bake
    from .plate import plate_rows

    def bake_fn(vertices, faces, res, bounds, **params):
        if params.pop(NUMPY, False):  # a numpy-only prototype (PROTOTYPES)
            return reference_bake((vertices, faces), res, bounds=bounds, **params)
        return bake((vertices, faces), res, bounds=bounds, context=ctx, **params)

    return plate_rows(bake_fn, methods or PLATE_METHODS, resolutions, phases)


def write_reports(rows: list[dict], info: dict, out_dir: Path,
                  plate: Optional[list[dict]] = None) -> dict[str, Path]:
    if not out_dir.is_dir():
        try:
            out_dir.mkdir(parents=True)
        except OSError as exc:
            raise AogpuError(f"cannot create output folder {out_dir}: {exc}") from None

    paths = {"csv": out_dir / "accuracy.csv", "md": out_dir / "accuracy.md", "png": out_dir / "accuracy.png",
             "json": out_dir / "accuracy.json"}
    with atomic_path(paths["csv"]) as tmp:
        tmp.write_text(to_csv(rows))
    with atomic_path(paths["json"]) as tmp:
        tmp.write_text(json.dumps({"info": info, "rows": rows}, indent=1))
    markdown = to_markdown(rows, info)
    if plate:
        from .plate import plate_markdown

        markdown += "\n" + plate_markdown(plate)
        paths["plate_csv"] = out_dir / "plate.csv"
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(plate[0]), lineterminator="\n")
        w.writeheader()
        for r in plate:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
        with atomic_path(paths["plate_csv"]) as tmp:
            tmp.write_text(buf.getvalue())
    with atomic_path(paths["md"]) as tmp:
        tmp.write_text(markdown)
    plot(rows, paths["png"], info["renderer"])
    return paths
