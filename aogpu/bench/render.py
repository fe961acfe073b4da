"""Cost of the AO term in a render pass: plain shading vs shading with aoVolumeOcclusion.

    python -m aogpu.bench.render [--size 1920x1080] [--runs 9] [--mesh PATH]

Draws the standard scene (ground, one mesh, key + ambient light) into the offscreen
framebuffer, finished with glFinish, readback excluded. Rows: the figure's camera and a
close-up where the volume covers most of the screen. Prints medians over ``--runs`` draws
after a warm-up, taken round-robin over the passes, and the ratio to the plain pass.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from typing import Optional, Sequence

import numpy as np

from ..bake import bake
from ..gl.context import Context
from ..mesh import load_mesh
from ..models import demo_model
from ..render.figure import View, standard_scene
from ..render.renderer import Renderer
from ..render.transforms import transform_points


def _coverage(renderer: Renderer, scene) -> float:
    """Fraction of pixels whose surface lies inside a volume (where the library samples)."""
    data = renderer.render(scene, output="data")
    drawn = np.any(data[..., 1:] != 0, axis=-1)
    world = data[..., 1:].reshape(-1, 3)
    inside = np.zeros(len(world), bool)
    for o in scene.volumes:
        uvw = transform_points(o.world_to_volume(), world)
        inside |= np.all((uvw >= 0) & (uvw <= 1), axis=1)
    return float((inside & drawn.ravel()).mean())


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aogpu.bench.render", description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--mesh", default=None, help="mesh file (default: the built-in model)")
    parser.add_argument("-r", "--resolution", type=int, default=32)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))

    ctx = Context()
    mesh = load_mesh(args.mesh) if args.mesh else load_mesh(demo_model())
    volume = bake(mesh, args.resolution, context=ctx)
    print(f"GL_RENDERER: {ctx.renderer}")
    print(f"mesh: {args.mesh or 'built-in model'} ({len(mesh.faces)} faces), volume "
          f"{'x'.join(map(str, volume.resolution))}, image {width}x{height}, median of {args.runs} draws")
    print(f"{'camera':<10} {'inside vol':>10} {'pass':<12} {'ms':>8} {'x plain':>8}")
    with Renderer((width, height), ctx) as renderer:
        for label, view in (("figure", View()), ("close-up", View(distance=0.45, elevation=35.0))):
            scene, _ = standard_scene(mesh, volume, view, width / height)
            cover = _coverage(renderer, scene)
            # Round-robin over the passes, so load from other processes hits all of them alike.
            passes = {"plain": dict(ao=False), "AO exact": dict(ao=True, form_factor="exact"),
                      "AO fast": dict(ao=True, form_factor="fast"),
                      "AO + bounce": dict(ao=True, form_factor="exact", bounce=True)}
            times: dict = {name: [] for name in passes}
            for name, kwargs in passes.items():
                renderer.time_draw(scene, runs=1, **kwargs)              # compile and warm up
            for _ in range(args.runs):
                for name, kwargs in passes.items():
                    times[name] += renderer.time_draw(scene, runs=1, **kwargs)[-1:]
            rows = [(name, statistics.median(t)) for name, t in times.items()]
            plain = rows[0][1]
            for name, seconds in rows:
                print(f"{label:<10} {cover:>9.0%} {name:<12} {seconds * 1e3:>8.2f} {seconds / plain:>8.2f}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
