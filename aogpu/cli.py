"""The ``aogpu`` command: bake, info, demo.

Every failure prints one line on stderr and exits with code 2; outputs are written to a
temporary file and renamed, so a failure never leaves a partial file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from .errors import AogpuError, GridError, OutputError


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse prints usage over several lines
        self.exit(2, f"aogpu: error: {message} (see aogpu --help)\n")


def _resolution(text: str):
    parts = text.split(",")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution must be N or NX,NY,NZ integers, got {text!r}") from None
    if len(values) == 1:
        return values[0]
    if len(values) == 3:
        return tuple(values)
    raise argparse.ArgumentTypeError(f"resolution must be N or NX,NY,NZ, got {text!r}")


def _format_timings(timings: dict) -> str:
    stages = [k for k in ("upload", "voxelize", "sweep", "encode", "readback") if k in timings]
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
    from .bake import bake
    from .gl.context import Context

    if args.out is not None and Path(args.out).suffix.lower() != ".npz":
        raise OutputError(f"output {args.out} must end in .npz")
    ctx = Context(args.backend)
    volume = bake(args.mesh, args.resolution, eps=args.eps, two_sided=args.two_sided,
                  combine=args.combine, exclude_self=not args.keep_self, context=ctx)
    nx, ny, nz = volume.resolution
    dropped = volume.settings["dropped_faces"]
    line = (f"{Path(args.mesh).name}: {volume.settings['faces']} faces"
            + (f" ({dropped} zero-area dropped)" if dropped else "")
            + f", {nx}x{ny}x{nz} | {_format_timings(volume.timings)} | {ctx.renderer}")
    if args.out is not None:
        volume.save(args.out)
        line += f" -> {args.out}"
    print(line)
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


def cmd_demo(args: argparse.Namespace) -> int:
    from .bake import bake
    from .gl.context import Context
    from .models import demo_model
    from .render.slices import slice_montage

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise OutputError(f"output {out} must end in .png")
    ctx = Context(args.backend)
    model = demo_model()
    volume = bake(model, args.resolution, context=ctx)
    _save_png(slice_montage(volume, axis="y"), out)
    nx, ny, nz = volume.resolution
    print(f"demo model: {len(model.faces)} faces, {nx}x{ny}x{nz} | {_format_timings(volume.timings)} "
          f"| {ctx.renderer} -> {out}")
    return 0


def _default_meshes() -> Path:
    import os

    env = os.environ.get("AOGPU_MESHES")
    if env:
        return Path(env)
    here = Path("../shared/meshes")
    beside_repo = Path(__file__).resolve().parents[2] / "shared" / "meshes"
    return here if here.is_dir() or not beside_repo.is_dir() else beside_repo


def cmd_bench_accuracy(args: argparse.Namespace) -> int:
    from .bench.accuracy import Settings, default_methods, find_meshes, run, to_markdown, write_reports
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
    ctx = Context(args.backend)
    rows, info = run(find_meshes(folder, names), default_methods(args.quick), settings, ctx,
                     progress=not args.no_progress, ups=ups)
    paths = write_reports(rows, info, Path(args.out))
    if not args.no_table:
        print(to_markdown(rows, info).split("### All results")[0].rstrip())
    print(f"GL_RENDERER: {ctx.renderer} -> {paths['md']}, {paths['csv']}, {paths['png']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="aogpu", description="Bake directional ambient-occlusion volumes on the GPU.")
    parser.add_argument("--backend", choices=["egl", "osmesa"], default=None,
                        help="GL backend (default: $AOGPU_BACKEND, else EGL then OSMesa)")
    sub = parser.add_subparsers(dest="command", parser_class=_OneLineParser)

    p = sub.add_parser("bake", help="bake a mesh into a volume")
    p.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, GLB/glTF)")
    p.add_argument("-r", "--resolution", type=_resolution, default=32, help="N or NX,NY,NZ (default 32)")
    p.add_argument("--eps", type=float, default=0.5, help="bounds growth parameter (default 0.5)")
    p.add_argument("--two-sided", action="store_true", help="seed back faces too")
    p.add_argument("--combine", default="scaled", help="sweep combine function (scaled, willmott, average, "
                   "max, blend; default scaled)")
    p.add_argument("--keep-self", action="store_true",
                   help="keep each cell's own seed in what it sees (Willmott's published sweep: "
                   "--combine willmott --keep-self)")
    p.add_argument("-o", "--out", default=None, help="write the volume to OUT.npz")
    p.set_defaults(func=cmd_bake)

    p = sub.add_parser("bench", help="benchmarks (accuracy: run time against error)")
    bench = p.add_subparsers(dest="bench", parser_class=_OneLineParser, required=True)
    b = bench.add_parser("accuracy", help="bake time against AO error vs ray-traced ground truth")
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
    b.set_defaults(func=cmd_bench_accuracy)

    p = sub.add_parser("info", help="print the GL backend, renderer and limits")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("demo", help="bake the built-in model and write a PNG of its volume")
    p.add_argument("-r", "--resolution", type=_resolution, default=32)
    p.add_argument("-o", "--out", default="aogpu-demo.png", help="output PNG (default aogpu-demo.png)")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return args.func(args)
    except AogpuError as exc:
        message = " ".join(str(exc).split())
        print(f"aogpu: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
