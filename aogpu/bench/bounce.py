"""``aogpu bench bounce``: the first bounce against one-bounce Embree ground truth.

Per shared mesh at one resolution (default 32^3): the ground receivers of ``aogpu bench
accuracy``, lit by the renderer's default lights (``aogpu.render.scene.Lights``: sky, key light
and its direction, world +y up, turned into the mesh's frame by its up axis), a Lambertian model
of albedo ``--albedo`` (default the volume default, 0.5) and a Lambertian ground. The truth is
:func:`aogpu.groundtruth.bounce_ground_truth` (sun and sky light off the model, with its
shadows and sky occlusion). Compared, as RMSE of the ground's indirect irradiance:

* ``ambient x (1 - AO)``: the sky the volume leaves, no bounce;
* ``ambient x (1 - AO) + bounce``: plus ``aoVolumeBounce`` (numpy mirror), per lobe.

A second table takes the AO term from the ray tracer, so only the bounce's own error is left.
Lights are one channel (the mean of the RGB defaults); every term is linear in them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .. import evaluate
from ..bake import bake
from ..errors import MeshError
from ..gl.context import Context
from ..grid import PROPAGATIONS
from ..solid_angle import COMPOSITIONS
from ..groundtruth import MESH_UP, bounce_ground_truth, parse_up
from ..mesh import DEFAULT_ALBEDO, load_mesh
from ..options import BakeOptions
from ..render.scene import Lights
from ..render.transforms import up_rotation
from .accuracy import find_meshes


def mesh_light(up: str, lights: Lights = Lights()) -> np.ndarray:
    """The lights' key direction (world, +y up) in the coordinates of a mesh whose ``up`` axis
    (``'+z'``, ``'-y'``, ...) stands up in the world; (3,) unit."""
    axis = up.lstrip("+")
    rot = up_rotation(axis)[:3, :3]                      # mesh -> world
    return rot.T @ lights.direction()


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def scene_lights(key_scale: float = 1.0, key_elevation: Optional[float] = None) -> Lights:
    """The renderer's default lights, the key light's irradiance times ``key_scale`` and, if
    given, its elevation (degrees above the ground) changed at the same azimuth."""
    base = Lights()
    direction = base.direction()
    if key_elevation is not None:
        horizontal = direction * [1.0, 0.0, 1.0]
        horizontal /= np.linalg.norm(horizontal)
        e = np.radians(key_elevation)
        direction = np.cos(e) * horizontal + [0.0, np.sin(e), 0.0]
    return Lights(ambient=base.ambient, key_color=tuple(np.asarray(base.key_color) * key_scale),
                  key_direction=tuple(direction))


def grey_albedo(options: BakeOptions) -> float:
    """The bench's model albedo: ``options.albedo``, which must be grey (None: the default)."""
    colour = options.albedo if options.albedo is not None else DEFAULT_ALBEDO
    if len(set(float(c) for c in colour)) != 1:
        raise MeshError(f"the bounce benchmark needs a grey albedo, got {tuple(colour)}")
    return float(colour[0])


def run(meshes: Sequence[Path], options: BakeOptions = BakeOptions(resolution=32), receivers: int = 1000,
        rays: int = 512, context: Optional[Context] = None, use_cache: bool = True,
        ups: Optional[dict] = None, lights: Optional[Lights] = None) -> tuple[list[dict], str]:
    """One row per mesh (dict of the measured numbers) and the GL_RENDERER used. The volumes
    are baked with ``options`` (resolution, propagation: the AO term both sides use; a grey
    albedo, the model's in the truth too)."""
    albedo = grey_albedo(options)
    options = BakeOptions.resolve(options, albedo=(albedo,) * 3)
    ctx = context or Context()
    lights = lights or Lights()
    e_sky = float(np.mean(lights.ambient))
    e_sun = float(np.mean(lights.key_color))
    rows = []
    for path in meshes:
        mesh = load_mesh(path)
        up = (ups or {}).get(mesh.name) or MESH_UP.get(mesh.name)
        if up is None:
            raise MeshError(f"no up axis known for {mesh.name}; pass --up {mesh.name}=AXIS")
        light = mesh_light(up, lights)
        start = time.perf_counter()
        truth, cached = bounce_ground_truth(mesh, up, light, receivers, rays, use_cache=use_cache)
        truth_s = time.perf_counter() - start
        volume = bake(mesh, options, context=ctx)
        p, n, up_v = truth.points, truth.normals, parse_up(up)
        occ = evaluate.volume_occlusion(volume.data, volume.bounds, p, n)
        want = truth.indirect(albedo, e_sun, e_sky)
        want_bounce = truth.bounce(albedo, e_sun, e_sky)
        row = {"mesh": mesh.name, "truth_bounce_mean": float(want_bounce.mean()),
               "truth_bounce_max": float(want_bounce.max()), "truth_seconds": truth_s, "cached": cached,
               "truth_noise": float(np.sqrt(np.mean((albedo * (e_sun * truth.sun_stderr + e_sky * truth.sky_stderr)) ** 2))),
               "ao_rmse": rmse(occ, truth.occlusion),
               "no_bounce": rmse(e_sky * (1.0 - occ), want),
               "no_bounce_true_ao": rmse(e_sky * (1.0 - truth.occlusion), want),
               # The floor any bounce term has on this volume's AO: the exact bounce added.
               "exact_bounce": rmse(e_sky * (1.0 - occ) + want_bounce, want)}
        for lobe in evaluate.BOUNCE_LOBES:
            b = evaluate.volume_bounce(volume.data, volume.bounds, p, n, light, up_v, albedo, e_sun, e_sky,
                                       lobe=lobe)[:, 0]
            row[lobe] = rmse(e_sky * (1.0 - occ) + b, want)
            # With the true AO term the indirect light's error is the bounce's own error.
            row[f"{lobe}_bounce_only"] = rmse(b, want_bounce)
            row[f"{lobe}_bias"] = float(np.mean(b - want_bounce))
        row["zero_bounce_only"] = rmse(0.0 * want_bounce, want_bounce)
        rows.append(row)
    return rows, ctx.renderer


def to_markdown(rows: list[dict], renderer: str, options: BakeOptions, receivers: int, rays: int,
                lights: Optional[Lights] = None) -> str:
    lights = lights or Lights()
    albedo = grey_albedo(options)
    elevation = np.degrees(np.arcsin(lights.direction()[1]))
    lines = [f"GL_RENDERER: {renderer}",
             f"{options.resolution}^3 volumes ({options.propagation} propagation), {receivers} ground receivers x {rays} rays (+4 sky rays per hit), "
             f"albedo {albedo:g}, sky {np.mean(lights.ambient):.3f}, key {np.mean(lights.key_color):.3f} "
             f"at {elevation:.0f} deg elevation", "",
             "Ground's indirect irradiance, RMSE against the truth (ratio to no bounce; goal <= 0.5):", "",
             "| mesh | mean bounce (truth) | AO RMSE | no bounce | + bounce, sphere | ratio | + bounce, clamped | ratio | + exact bounce | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['truth_bounce_mean']:.4f} | {r['ao_rmse']:.4f} | {r['no_bounce']:.4f} "
                     f"| {r['sphere']:.4f} | {r['sphere'] / r['no_bounce']:.2f} | {r['clamped']:.4f} "
                     f"| {r['clamped'] / r['no_bounce']:.2f} | {r['exact_bounce']:.4f} "
                     f"| {r['exact_bounce'] / r['no_bounce']:.2f} |")
    mean = {k: statistics.mean(r[k] for r in rows) for k in ("no_bounce", "sphere", "clamped", "exact_bounce")}
    lines.append(f"| mean | | | {mean['no_bounce']:.4f} | {mean['sphere']:.4f} | {mean['sphere'] / mean['no_bounce']:.2f} "
                 f"| {mean['clamped']:.4f} | {mean['clamped'] / mean['no_bounce']:.2f} "
                 f"| {mean['exact_bounce']:.4f} | {mean['exact_bounce'] / mean['no_bounce']:.2f} |")
    lines += ["", "The same with the ray-traced AO term, so only the bounce's own error is left: RMSE of the "
              "bounce against the true bounce (no bounce = the true bounce's RMS; bias = mean(estimate - truth); "
              "noise = RMS of the truth's standard error):", "",
              "| mesh | no bounce | sphere | ratio | bias | clamped | ratio | bias | truth noise |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        z = r["zero_bounce_only"]
        lines.append(f"| {r['mesh']} | {z:.4f} | {r['sphere_bounce_only']:.4f} | {r['sphere_bounce_only'] / z:.2f} "
                     f"| {r['sphere_bias']:+.4f} | {r['clamped_bounce_only']:.4f} | {r['clamped_bounce_only'] / z:.2f} "
                     f"| {r['clamped_bias']:+.4f} | {r['truth_noise']:.4f} |")
    ratio = {k: statistics.mean(r[f"{k}_bounce_only"] / r["zero_bounce_only"] for r in rows) for k in ("sphere", "clamped")}
    lines.append(f"| mean ratio | | | {ratio['sphere']:.2f} | | | {ratio['clamped']:.2f} | | |")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None, default_meshes: Optional[Path] = None) -> int:
    parser = argparse.ArgumentParser(prog="aogpu bench bounce", description=__doc__.split("\n")[0])
    parser.add_argument("--meshes", default=None, help="folder of .obj meshes (default ../shared/meshes)")
    parser.add_argument("--mesh", action="append", help="only this mesh name (repeatable)")
    parser.add_argument("-r", "--resolution", type=int, default=32)
    parser.add_argument("--receivers", type=int, default=1000)
    parser.add_argument("--rays", type=int, default=512)
    parser.add_argument("--albedo", type=float, default=DEFAULT_ALBEDO[0], help="model albedo (grey)")
    parser.add_argument("--key-scale", type=float, default=1.0,
                        help="key light irradiance times this (default 1: the renderer's default lights)")
    parser.add_argument("--key-elevation", type=float, default=None,
                        help="key light elevation in degrees (default the renderer's, 53)")
    parser.add_argument("--no-cache", action="store_true", help="recompute the ground truth")
    parser.add_argument("--propagation", choices=PROPAGATIONS, default="sweep",
                        help="the bake's propagation, which gives the AO term on both sides (default sweep)")
    parser.add_argument("--composition", choices=COMPOSITIONS, default="bands",
                        help="the solid-angle propagation's composition (default bands)")
    args = parser.parse_args(argv)
    if not args.key_scale > 0 or (args.key_elevation is not None and not 0 < args.key_elevation < 90):
        parser.error("--key-scale must be > 0 and --key-elevation within (0, 90) degrees")
    lights = scene_lights(args.key_scale, args.key_elevation)
    folder = Path(args.meshes) if args.meshes else (default_meshes or Path("../shared/meshes"))
    options = BakeOptions(resolution=args.resolution, albedo=(args.albedo,) * 3, propagation=args.propagation,
                          composition=args.composition)
    rows, renderer = run(find_meshes(folder, args.mesh), options, args.receivers, args.rays,
                         use_cache=not args.no_cache, lights=lights)
    print(to_markdown(rows, renderer, options, args.receivers, args.rays, lights))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
