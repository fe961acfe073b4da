"""The ``aogpu`` command: bake, export, info, demo, render, bench.

Every failure prints one line on stderr and exits with code 2; outputs are written to a
temporary file and renamed, so a failure never leaves a partial file. Ctrl-C and SIGTERM
take the same path (temporaries removed, GL contexts released), print ``aogpu: interrupted``
and exit with 130 and 143 (:mod:`aogpu.interrupt`).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional, Sequence

import numpy as np

from .errors import AogpuError, GridError, OutputError
from .interrupt import exit_code, handle_signals, interrupted, stderr_line, test_pause
from .options import BakeOptions
from .solid_angle import COMPOSITIONS


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse prints usage over several lines
        self.exit(2, f"aogpu: error: {message} (see aogpu --help)\n")


def _image_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        width, height = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise argparse.ArgumentTypeError(f"size must be within 16..8192 pixels per side, got {text!r}")
    return width, height


def _format_timings(timings: dict) -> str:
    """Stage times and ``total``, the wall time of the whole bake() call (ms)."""
    # aogpu.bake.STAGES with its DISTANCE_STAGE in place (not imported: the CLI loads GL lazily)
    order = ("prepare", "upload", "voxelize", "sweep", "distance", "encode", "readback")
    stages = [k for k in order if k in timings]
    parts = [f"{k} {timings[k] * 1e3:.2f}" for k in stages]
    return " | ".join(parts) + f" | total {timings['total'] * 1e3:.2f} ms"


def _save_png(image, path: Path) -> None:
    from .atomic import atomic_path

    if path.suffix.lower() != ".png":
        raise OutputError(f"output {path} must end in .png")
    with atomic_path(path, suffix=".png") as tmp:
        try:
            image.save(tmp, format="PNG")
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {exc}") from None


def cmd_bake(args: argparse.Namespace) -> int:
    if _is_batch(args):
        return _bake_batch(args)
    from .bake import bake
    from .gl.context import Context
    from .mesh import load_mesh

    mesh = args.mesh[0]
    if args.out is not None:
        _check_volume_output(Path(args.out), args.encoding)
    ctx = Context(args.backend)
    start = time.perf_counter()
    test_pause("load")
    mesh = load_mesh(mesh)
    loaded = time.perf_counter() - start
    test_pause("bake")
    volume = bake(mesh, BakeOptions.from_args(args), context=ctx)
    # The command's bake is the load too: fold it into prepare and the wall-clock total.
    volume.timings["prepare"] += loaded
    volume.timings["total"] = time.perf_counter() - start
    line = _bake_line(Path(args.mesh[0]).name, volume) + f" | {ctx.renderer}"
    if args.out is not None:
        from .export import write

        write(volume, args.out, args.encoding)
        line += f" -> {args.out}"
    print(line)
    return 0


def _bake_line(name: str, volume) -> str:
    nx, ny, nz = volume.resolution
    dropped = volume.settings["dropped_faces"]
    return (f"{name}: {volume.settings['faces']} faces" + (f" ({dropped} zero-area dropped)" if dropped else "")
            + f", {nx}x{ny}x{nz} | {_format_timings(volume.timings)}")


def _is_batch(args: argparse.Namespace) -> bool:
    """Several inputs, a glob pattern, a folder, or an output named as a folder (``OUTDIR/``):
    a batch bake. (``-o NAME`` that happens to be a folder stays an error for one mesh.)"""
    one = args.mesh[0]
    return (len(args.mesh) > 1 or glob.has_magic(one) or Path(one).is_dir()
            or (args.out is not None and args.out.endswith(("/", os.sep))))


def _bake_batch(args: argparse.Namespace) -> int:
    """``aogpu bake A B ... -o OUTDIR/``: one context, the next mesh loading while one bakes,
    a line per file (failures on stderr), exit code 2 if any failed. Interrupted, it keeps
    what is written and names the files not done."""
    from tqdm import tqdm  # here, not at the top: ~15 ms that a single bake doesn't need

    from .batch import bake_many, expand_inputs
    from .export import FORMATS, write
    from .gl.context import Context

    start = time.perf_counter()
    options = BakeOptions.from_args(args)  # refuse bad settings before anything is made
    files, missing = expand_inputs(args.mesh)
    out_dir = Path(args.out) if args.out is not None else None
    suffix = "." + args.format
    if out_dir is not None:
        if (out_dir.exists() and not out_dir.is_dir()) or (not out_dir.exists() and out_dir.suffix.lower() in FORMATS):
            raise OutputError(f"a batch bake writes one file per mesh into a folder; {out_dir} names a file "
                              "(give -o OUTDIR/)")
        allowed = FORMATS[suffix][0]
        if args.encoding is not None and args.encoding not in allowed:
            raise OutputError(f"{suffix} files hold {' or '.join(allowed)}, not --encoding {args.encoding}")
        targets: dict[Path, Path] = {}
        for f in files:
            target = out_dir / (f.stem + suffix)
            if target in targets and targets[target] != f:
                raise OutputError(f"{targets[target]} and {f} would both write {target}; bake them into "
                                  "separate folders")
            targets[target] = f
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot make the output folder {out_dir}: {exc.strerror or exc}") from None
    failed = [text for text, _ in missing]
    for text, exc in missing:
        _print_error(f"{text}: {exc}")
    ctx = Context(args.backend)
    done: list[Path] = []
    bar = tqdm(total=len(files), unit="mesh", desc="aogpu bake", leave=False, disable=None, file=sys.stderr)
    try:
        for result in bake_many(files, options, context=ctx):
            path = result.source
            if result.ok and out_dir is not None:
                try:
                    write(result.volume, out_dir / (path.stem + suffix), args.encoding)
                except AogpuError as exc:
                    result.error = exc
            if result.ok:
                line = _bake_line(path.name, result.volume) + f" | waited for load {result.load_seconds * 1e3:.2f} ms"
                bar.write(line + (f" -> {out_dir / (path.stem + suffix)}" if out_dir is not None else ""),
                          file=sys.stdout)
            else:
                failed.append(str(path))
                bar.clear()
                _print_error(f"{path}: {result.error}")
            done.append(path)
            bar.update(1)
    except KeyboardInterrupt as exc:
        bar.close()
        # main() prints the one line, naming what is not done; finished outputs stay.
        raise interrupted(exc, [str(f) for f in files[len(done):]]) from None
    bar.close()
    n_ok = len(done) - len(failed) + len(missing)
    print(f"{n_ok} of {len(files) + len(missing)} baked in {time.perf_counter() - start:.3f} s | {ctx.renderer}"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 2 if failed else 0


def _print_error(message: str) -> None:
    print(f"aogpu: error: {' '.join(message.split())}", file=sys.stderr)


def _check_volume_output(out: Path, encoding: Optional[str]) -> None:
    """Refuse a bad output name or encoding before any work is done."""
    from .export import FORMATS

    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"output {out} has no known volume extension; use one of {', '.join(FORMATS)}")
    allowed = FORMATS[suffix][0]
    if encoding is not None and encoding not in allowed:
        raise OutputError(f"{suffix} files hold {' or '.join(allowed)}, not --encoding {encoding}")
    if not out.parent.is_dir():
        # Fail before the bake, not after it; atomic_path checks again when writing.
        raise OutputError(f"cannot write {out}: folder {out.parent} does not exist")


def cmd_export(args: argparse.Namespace) -> int:
    from .export import FORMATS, read, write

    out = Path(args.out)
    if args.field == "distance":
        from .export.distance import write_distance

        volume = read(args.volume)
        encoding = args.encoding or "r16f"
        write_distance(volume, out, encoding)
        nx, ny, nz = volume.resolution
        signed = "signed" if volume.settings["distance"].get("signed") else "unsigned"
        print(f"{args.volume}: distance field {nx}x{ny}x{nz} ({signed}, mesh units) -> {out} ({encoding})")
        return 0
    _check_volume_output(out, args.encoding)
    volume = read(args.volume)
    write(volume, out, args.encoding)
    nx, ny, nz = volume.resolution
    encoding = args.encoding or FORMATS[out.suffix.lower()][1]
    extra = f" + {out.with_suffix('.json').name}" if out.suffix.lower() == ".raw" else ""
    print(f"{args.volume}: {nx}x{ny}x{nz} -> {out}{extra} ({encoding})")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from .gl.context import Context

    ctx = Context(args.backend)
    print(f"backend: {ctx.backend}")
    print(f"GL_RENDERER: {ctx.renderer}")
    print(f"GL_VERSION: {ctx.version}")
    print(f"GL_VENDOR: {ctx.gl.info['GL_VENDOR']}")
    for key, value in ctx.limits().items():
        print(f"{key}: {value}")
    print(f"context creation: {ctx.creation_seconds * 1e3:.1f} ms")
    return 0


def _write_figure(mesh, volume, ctx, args, out: Path) -> tuple[str, float]:
    """Render the paper's figure for ``mesh``/``volume`` into ``out``; returns (up, seconds)."""
    from .render.figure import View, distance_figure, figure
    from .render.renderer import Renderer

    view = View(azimuth=args.azimuth, elevation=args.elevation, distance=args.distance,
                fov_y=args.fov, up=args.up)
    start = time.perf_counter()
    # A volume with a distance field gets the distance figure (slices, soft shadow).
    make = distance_figure if volume.distance is not None else figure
    with Renderer(args.size, ctx) as renderer:
        image, up = make(mesh, volume, renderer, view, form_factor=args.form_factor,
                         labels=not args.no_labels)
    seconds = time.perf_counter() - start
    _save_png(image, out)
    return up, seconds


def _write_bounce_figure(mesh, volume, ctx, args, out: Path) -> tuple[str, float]:
    """``render --bounce``: the scene without and with the first bounce, and the bounce light.
    The model is drawn in the volume's albedo when the bake had one (``--albedo`` or the
    mesh's colours), else in the renderer's default colour."""
    import time

    from .render.figure import View, bounce_figure
    from .render.renderer import Renderer
    from .render.scene import SceneObject, drawn_albedo

    view = View(azimuth=args.azimuth, elevation=args.elevation, distance=args.distance,
                fov_y=args.fov, up=args.up)
    albedo = drawn_albedo(volume, SceneObject.albedo)   # the dataclass default: the renderer's clay
    start = time.perf_counter()
    with Renderer(args.size, ctx) as renderer:
        image, up = bounce_figure(mesh, volume, renderer, view, albedo, form_factor=args.form_factor,
                                  labels=not args.no_labels)
    seconds = time.perf_counter() - start
    _save_png(image, out)
    return up, seconds


def cmd_demo(args: argparse.Namespace) -> int:
    from .bake import bake
    from .gl.context import Context
    from .mesh import load_mesh
    from .models import demo_model
    from .render.slices import slice_montage

    out = Path(args.out)
    for path in (out, Path(args.slices) if args.slices else None):
        if path is not None and path.suffix.lower() != ".png":
            raise OutputError(f"output {path} must end in .png")
    ctx = Context(args.backend)
    model = load_mesh(demo_model())
    volume = bake(model, BakeOptions.from_args(args), context=ctx)
    up, seconds = _write_figure(model, volume, ctx, args, out)
    if args.slices:
        _save_png(slice_montage(volume, axis="y"), Path(args.slices))
    nx, ny, nz = volume.resolution
    print(f"demo model: {len(model.faces)} faces, {nx}x{ny}x{nz} | {_format_timings(volume.timings)} "
          f"| figure {seconds * 1e3:.0f} ms | {ctx.renderer} -> {out}"
          + (f", {args.slices}" if args.slices else ""))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .bake import bake
    from .gl.context import Context
    from .mesh import load_mesh
    from .export import load

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise OutputError(f"output {out} must end in .png")
    ctx = Context(args.backend)
    mesh = load_mesh(args.mesh)
    if args.volume:
        volume = load(args.volume)
        lo, hi = mesh.bounds
        if np.any(lo < volume.bounds[0]) or np.any(hi > volume.bounds[1]):
            raise GridError(f"volume {args.volume} does not enclose {args.mesh} (bounds "
                            f"{volume.bounds.tolist()}); bake it from this mesh")
        baked = f"volume {Path(args.volume).name}"
    else:
        volume = bake(mesh, BakeOptions.from_args(args), context=ctx)
        baked = f"bake {volume.timings['total'] * 1e3:.1f} ms"
    if args.bounce:
        up, seconds = _write_bounce_figure(mesh, volume, ctx, args, out)
    else:
        up, seconds = _write_figure(mesh, volume, ctx, args, out)
    nx, ny, nz = volume.resolution
    print(f"{Path(args.mesh).name}: {len(mesh.faces)} faces, {nx}x{ny}x{nz}, up {up} | {baked} "
          f"| figure {seconds * 1e3:.0f} ms | {ctx.renderer} -> {out}")
    return 0


def cmd_bench_stages(args: argparse.Namespace) -> int:
    from .bench.stages import main as bench_main

    meshes = [Path(m) for m in args.meshes]
    for m in meshes:
        if not m.is_file():
            raise OutputError(f"benchmark mesh not found: {m}")
    print(bench_main(meshes, args.resolutions, args.repeats, args.backend, processes=args.processes,
                     propagations=args.propagation, raycast_rays=args.raycast))
    return 0


def cmd_bench_passes(args: argparse.Namespace) -> int:
    from .bench.passes import main as bench_main

    meshes = _bench_meshes(args.meshes, False)
    if args.repeats < 1:
        raise GridError(f"--repeats must be at least 1, got {args.repeats}")
    print(bench_main(meshes, args.resolutions, args.repeats, args.backend, propagation=args.propagation,
                     composition=args.composition, distance=args.distance_field))
    return 0


def cmd_bench_distance(args: argparse.Namespace) -> int:
    from .bench.distance import main as bench_main

    meshes = _bench_meshes(args.meshes, False)
    print(bench_main(meshes, args.resolutions, args.repeats, args.backend))
    return 0


def _add_view_options(p: argparse.ArgumentParser) -> None:
    from .render.transforms import UP_AXES

    p.add_argument("--size", type=_image_size, default=(320, 240), metavar="WxH",
                   help="size of each of the five panels in pixels (default 320x240)")
    p.add_argument("--up", choices=("auto",) + UP_AXES, default="auto",
                   help="mesh axis that points up; auto picks the base the mesh stands on "
                        "(plant2: z, fandisk: -z, teapot/bunny/spot: y)")
    p.add_argument("--azimuth", type=float, default=35.0, help="camera azimuth about up, degrees (default 35)")
    p.add_argument("--elevation", type=float, default=25.0, help="camera elevation, degrees (default 25)")
    p.add_argument("--distance", type=float, default=1.0,
                   help="camera distance, 1 = the model's box just fits the panel (default 1.0)")
    p.add_argument("--fov", type=float, default=30.0, help="vertical field of view, degrees (default 30)")
    p.add_argument("--form-factor", choices=("exact", "fast"), default="exact",
                   help="AO_FORM_FACTOR of the GLSL library (default exact)")
    p.add_argument("--no-labels", action="store_true", help="leave the panel titles out")


def _bench_meshes(given: Sequence[str], quick: bool) -> list[Path]:
    from .bench.speed import default_meshes, quick_meshes

    if given:
        paths = [Path(m) for m in given]
    else:
        shared = Path("..") / "shared" / "meshes"
        if not shared.is_dir():
            raise OutputError("no meshes given and ../shared/meshes not found; pass mesh files")
        paths = quick_meshes(shared) if quick else default_meshes(shared)
    for p in paths:
        if not p.is_file():
            raise OutputError(f"benchmark mesh not found: {p}")
    return paths


def cmd_bench_speed(args: argparse.Namespace) -> int:
    from .atomic import atomic_path
    from .bench.speed import run

    meshes = _bench_meshes(args.meshes, args.quick)
    resolutions = args.resolutions or ([16, 32] if args.quick else [16, 32, 64, 128])
    repeats = args.repeats or (3 if args.quick else 20)
    text = run(meshes, resolutions, repeats, scaling_mesh=meshes[-1], subdivisions=0 if args.quick else 2,
               backend=args.backend, progress=not args.no_progress,
               process_runs=args.processes if args.processes is not None else (2 if args.quick else 5))
    print(text)
    if args.out:
        with atomic_path(args.out) as tmp:
            tmp.write_text(text + "\n")
    return 0


ENCODING_CHOICES = ("rgba8", "rgba16f", "rgba32f")
ENCODING_HELP = ("texel encoding: rgba8 (UNORM, xyz*0.5+0.5; .ktx2/.raw), rgba16f (default for .ktx2/.exr/.raw) "
                 "or rgba32f (lossless; .npz is always rgba32f)")


def _default_meshes() -> Path:
    env = os.environ.get("AOGPU_MESHES")
    if env:
        return Path(env)
    here = Path("../shared/meshes")
    beside_repo = Path(__file__).resolve().parents[2] / "shared" / "meshes"
    return here if here.is_dir() or not beside_repo.is_dir() else beside_repo


def cmd_bench_accuracy(args: argparse.Namespace) -> int:
    from .bench.accuracy import (PLATE_METHODS, PROTOTYPES, Settings, default_methods, find_meshes, plate_params, run,
                                 run_plate, select_methods, to_markdown, write_reports)
    from .bench.plate import plate_markdown
    from .gl.context import Context

    folder = Path(args.meshes) if args.meshes else _default_meshes()
    ups = {}
    for item in args.up or []:
        name, sep, axis = item.partition("=")
        if not sep:
            raise GridError(f"--up takes MESH=AXIS (e.g. bunny=+y), got {item!r}")
        ups[name] = axis
    if args.quick:
        names = args.mesh or ["spot", "plant2"]
        settings = Settings(resolutions=args.resolutions or (16,), receivers=200, rays=64, repeats=2)
    else:
        names = args.mesh
        settings = Settings(resolutions=args.resolutions or (16, 32, 64), receivers=args.receivers,
                            rays=args.rays, repeats=args.repeats)
    if args.plate_phases < 1:
        raise GridError(f"--plate-phases must be at least 1 (1: the test's own grid), not {args.plate_phases}")
    labels = [lab for item in args.methods for lab in item.split(",") if lab] if args.methods else None
    methods = select_methods(default_methods(args.quick), labels)
    ctx = Context(args.backend)
    rows, info = run(find_meshes(folder, names), methods, settings, ctx,
                     progress=not args.no_progress, ups=ups)
    # The plate test at the resolutions of the goal (32 and 64) that this run has; --quick: its own.
    plate_res = [r for r in settings.resolutions if r >= 32] or list(settings.resolutions)
    plate_methods = dict(PLATE_METHODS)
    plate_methods.update({m.name: plate_params(m) for m in PROTOTYPES if any(x.name == m.name for x in methods)})
    plate = run_plate(ctx, plate_res, plate_methods, args.plate_phases) if not args.no_plate else None
    paths = write_reports(rows, info, Path(args.out), plate=plate)
    if not args.no_table:
        print(to_markdown(rows, info).split("### All results")[0].rstrip())
        if plate:
            print("\n" + plate_markdown(plate).rstrip())
    print(f"GL_RENDERER: {ctx.renderer} -> {paths['md']}, {paths['csv']}, {paths['png']}")
    return 0


def _forward_bench(name: str, rest: Sequence[str]) -> int:
    """``aogpu bench render|viewer|bounce ARGS``: those benchmarks keep their own command lines."""
    if name == "render":
        from .bench.render import main as forward
    elif name == "bounce":
        from .bench.bounce import main as bounce_main

        try:
            return bounce_main(list(rest), default_meshes=_default_meshes())
        except AogpuError as exc:
            print(f"aogpu: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
    else:
        from .bench.viewer import main as forward
    return forward(list(rest))


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="aogpu", description="Bake directional ambient-occlusion volumes on the GPU.")
    parser.add_argument("--backend", choices=["egl", "osmesa"], default=None,
                        help="GL backend (default: $AOGPU_BACKEND, else EGL then OSMesa)")
    sub = parser.add_subparsers(dest="command", parser_class=_OneLineParser)

    p = sub.add_parser("bake", help="bake a mesh into a volume, or many into a folder")
    p.add_argument("mesh", nargs="+", help="mesh file (OBJ, PLY, STL, OFF, GLB/glTF); several files, glob "
                   "patterns ('meshes/*.obj', quoted) or folders make a batch into the folder -o names")
    BakeOptions.add_arguments(p)
    p.add_argument("-o", "--out", default=None, help="write the volume to OUT.npz, .ktx2, .exr or .raw (+ .json); "
                   "for a batch a folder (OUTDIR/), one file per mesh named after it")
    p.add_argument("--encoding", choices=ENCODING_CHOICES, default=None, help=ENCODING_HELP)
    p.add_argument("--format", choices=("npz", "ktx2", "exr", "raw"), default="npz",
                   help="file format of a batch's outputs (default npz)")
    p.set_defaults(func=cmd_bake)

    p = sub.add_parser("export", help="convert a volume file to another format")
    p.add_argument("volume", help="volume file (.npz, .ktx2, .exr, .raw or its .json)")
    p.add_argument("-o", "--out", required=True, help="OUT.npz, .ktx2, .exr or .raw (+ .json)")
    p.add_argument("--encoding", choices=ENCODING_CHOICES + ("r16f", "r32f"), default=None,
                   help=ENCODING_HELP + "; the distance field: r16f (default) or r32f")
    p.add_argument("--field", choices=("occlusion", "distance"), default="occlusion",
                   help="occlusion (the RGBA volume, default) or distance (its one-channel distance field: "
                        ".ktx2, .exr or .raw; bake with --distance-field)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("info", help="print the GL backend, renderer and limits")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("demo", help="bake the built-in model and write its figure (see render)")
    BakeOptions.add_arguments(p, ("resolution",))
    p.add_argument("-o", "--out", default="aogpu-demo.png", help="output PNG (default aogpu-demo.png)")
    p.add_argument("--slices", default=None, metavar="PNG", help="also write a montage of the volume's slices")
    _add_view_options(p)
    p.set_defaults(func=cmd_demo)

    bench = sub.add_parser("bench", help="benchmarks that print tables")
    bench_sub = bench.add_subparsers(dest="bench", required=True, parser_class=_OneLineParser)
    p = bench_sub.add_parser("stages", help="median time per bake stage per mesh and resolution")
    p.add_argument("meshes", nargs="+", help="mesh files")
    p.add_argument("-r", "--resolutions", type=int, nargs="+", default=[32, 64])
    p.add_argument("-n", "--repeats", type=int, default=20)
    p.add_argument("--propagation", nargs="+", choices=["sweep", "solid-angle"], default=["sweep"],
                   help="bake(propagation=...) to time, one row each (default sweep)")
    p.add_argument("--processes", type=int, default=5, metavar="N",
                   help="also time whole `aogpu bake` processes, median of N (0: skip; default 5)")
    p.add_argument("--raycast", type=int, default=0, metavar="RAYS",
                   help="also time one ray-cast bake with RAYS rays per cell per mesh and resolution, "
                        "against the whole bakes (needs Embree; 0: skip, the default)")
    p.set_defaults(func=cmd_bench_stages)
    p = bench_sub.add_parser("distance", help="distance field: error against the exact surface distance and "
                             "the exact transform, sign, cost against the occlusion sweep")
    p.add_argument("meshes", nargs="*", help="mesh files (default: ../shared/meshes)")
    p.add_argument("-r", "--resolutions", type=int, nargs="+", default=[32, 64])
    p.add_argument("-n", "--repeats", type=int, default=5)
    p.set_defaults(func=cmd_bench_distance)
    p = bench_sub.add_parser("passes", help="time per compute pass of a bake (glFinish around each dispatch)")
    p.add_argument("meshes", nargs="*", help="mesh files (default: ../shared/meshes)")
    p.add_argument("-r", "--resolutions", type=int, nargs="+", default=[32, 64])
    p.add_argument("-n", "--repeats", type=int, default=5, help="timed bakes after one warm-up (default 5)")
    p.add_argument("--propagation", choices=["sweep", "solid-angle"], default="sweep")
    p.add_argument("--composition", choices=COMPOSITIONS, default="bands",
                   help="the solid-angle propagation's composition (BakeOptions.composition; default bands)")
    p.add_argument("--distance-field", action="store_true", help="bake the distance field too")
    p.set_defaults(func=cmd_bench_passes)
    p = bench_sub.add_parser("speed", help="stages, dispatch strategies, scaling, skips and cold start")
    p.add_argument("meshes", nargs="*", help="mesh files (default: ../shared/meshes)")
    p.add_argument("--quick", action="store_true", help="small smoke run (under a minute)")
    p.add_argument("-r", "--resolutions", type=int, nargs="+", default=None)
    p.add_argument("-n", "--repeats", type=int, default=None, help="runs per row (default 20, quick 3)")
    p.add_argument("-o", "--out", default=None, help="also write the tables to this Markdown file")
    p.add_argument("--processes", type=int, default=None, metavar="N",
                   help="whole `aogpu bake` processes timed per row, median (default 5, quick 2)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_bench_speed)
    b = bench_sub.add_parser("accuracy", help="bake time against AO error vs ray-traced ground truth")
    b.add_argument("--quick", action="store_true", help="a small run (< 1 minute): 2 meshes, 16^3, few methods")
    b.add_argument("--meshes", default=None, help="folder of .obj meshes (default ../shared/meshes)")
    b.add_argument("--mesh", action="append", help="only this mesh name (repeatable)")
    b.add_argument("-r", "--resolutions", type=lambda t: tuple(int(v) for v in t.split(",")), default=None,
                   help="comma-separated cube resolutions (default 16,32,64)")
    b.add_argument("--receivers", type=int, default=1000, help="receivers per class (default 1000)")
    b.add_argument("--rays", type=int, default=512, help="ground-truth rays per receiver (default 512)")
    b.add_argument("--repeats", type=int, default=5, help="timed GPU bakes per entry, median (default 5)")
    b.add_argument("--up", action="append", help="MESH=AXIS up axis for a mesh's ground plane, e.g. bunny=+y")
    b.add_argument("-o", "--out", default="bench-out", help="output folder (default bench-out)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--no-table", action="store_true", help="do not print the summary table")
    b.add_argument("--no-plate", action="store_true", help="skip the plate test (analytic truth)")
    b.add_argument("--plate-phases", type=int, default=1, metavar="N",
                   help="also run the plate test on N-1 grids shifted by k/N of a cell (default 1: its own grid)")
    b.add_argument("--methods", action="append", metavar="LABELS",
                   help="only these methods, comma-separated labels as in the table (e.g. solid-angle,raycast-64@n1); "
                        "also the numpy-only prototypes solid-angle-axes, solid-angle-zones, solid-angle-axes-zones, "
                        "solid-angle-visibility, solid-angle-visibility-finer, solid-angle-visibility-levels, "
                        "solid-angle-visibility-finer-own")
    b.set_defaults(func=cmd_bench_accuracy)
    # Listed for --help; main() hands their arguments over before parsing.
    bench_sub.add_parser("render", help="render pass with and without the AO term (its own --help)")
    bench_sub.add_parser("viewer", help="viewer frame time and bake-to-screen latency under Xvfb (its own --help)")
    bench_sub.add_parser("bounce", help="first bounce vs one-bounce Embree ground truth on the ground (its own --help)")

    p = sub.add_parser("render", help="bake a mesh and write the figure: model, field slice, AO "
                                      "term, scene without and with AO")
    p.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, GLB/glTF)")
    p.add_argument("-o", "--out", required=True, help="output PNG")
    BakeOptions.add_arguments(p, ("resolution", "two_sided", "combine", "exclude_self", "propagation", "composition",
                                  "albedo", "distance"))
    p.add_argument("--volume", default=None, metavar="NPZ", help="use a volume saved by aogpu bake instead of baking")
    p.add_argument("--bounce", action="store_true",
                   help="draw the first bounce instead: the scene with AO, with AO + bounce, and the bounce light")
    _add_view_options(p)
    p.set_defaults(func=cmd_render)
    _add_view_command(sub)
    return parser


def cmd_view(args: argparse.Namespace) -> int:
    from .viewer.app import run

    BakeOptions(propagation=args.propagation, composition=args.composition)  # refused before a window opens

    return run(args.meshes, size=args.size, window=args.window, up=args.up, resolution=args.resolution,
               screenshot_dir=args.screenshots, frames=args.frames, log=args.log, help_on=not args.no_help,
               spread=(args.propagation, args.composition))


def _view_resolution(text: str) -> int:
    # Checked here, when `aogpu view -r N` is given, so that building the parser for every
    # other command does not import the viewer (~40 ms).
    from .viewer.state import RESOLUTIONS

    try:
        value = int(text)
    except ValueError:
        value = 0
    if value not in RESOLUTIONS:
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from {', '.join(map(str, RESOLUTIONS))})")
    return value


def _add_view_command(sub) -> None:
    from .render.transforms import UP_AXES

    p = sub.add_parser("view", help="real-time viewer: orbit, toggle AO, move objects, re-bake live "
                                    "(needs the [viewer] extra and a display, or --window headless)")
    p.add_argument("meshes", nargs="+", metavar="MESH", help="mesh files, placed side by side")
    p.add_argument("--size", type=_image_size, default=(1280, 720), metavar="WxH", help="window size (default 1280x720)")
    p.add_argument("--window", choices=("pyglet", "glfw", "headless"), default="pyglet",
                   help="moderngl-window backend (default pyglet; headless draws on EGL with no display)")
    p.add_argument("--up", choices=("auto",) + UP_AXES, default="auto", help="mesh axis that points up (default auto)")
    p.add_argument("-r", "--resolution", type=_view_resolution, default=32,
                   help="start resolution, one of those the 1-4 keys choose (default 32)")
    p.add_argument("--propagation", choices=["sweep", "solid-angle"], default="sweep",
                   help="start propagation, which the I key switches (default sweep)")
    p.add_argument("--composition", choices=COMPOSITIONS, default="bands",
                   help="start composition of the solid-angle propagation, which the I key switches too "
                        "(default bands)")
    p.add_argument("--screenshots", default=".", metavar="DIR", help="folder the P key writes PNGs to (default .)")
    p.add_argument("--frames", type=int, default=0, help="quit after this many frames (default 0: when closed)")
    p.add_argument("--log", default=None, metavar="JSONL", help="write one JSON line per frame (timings)")
    p.add_argument("--no-help", action="store_true", help="start with the key help hidden")
    p.set_defaults(func=cmd_view)


def _run(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) >= 2 and argv[0] == "bench" and argv[1] in ("render", "viewer", "bounce"):
        return _forward_bench(argv[1], argv[2:])
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return args.func(args)
    except AogpuError as exc:
        _print_error(str(exc))
        return 2


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run one command; returns its exit code: 0, 2 on an error, 130 / 143 when SIGINT /
    SIGTERM stopped it (one line on stderr either way)."""
    try:
        with handle_signals():
            try:
                with _releasing_contexts():
                    return _run(argv)
            except KeyboardInterrupt as exc:  # the cleanup has run; a second signal is ignored
                return _interrupted(exc)
    except KeyboardInterrupt as exc:  # came while the handlers were being swapped
        return _interrupted(exc)


def _interrupted(exc: KeyboardInterrupt) -> int:
    print(stderr_line(exc), file=sys.stderr)
    return exit_code(exc)


@contextmanager
def _releasing_contexts() -> Iterator[None]:
    """Release the GL contexts the command made, however it ends (an interruption included)."""
    from .gl.context import owned_contexts

    before = set(owned_contexts())
    try:
        yield
    finally:
        for ctx in owned_contexts():
            if ctx not in before:
                ctx.release()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
