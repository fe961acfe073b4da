"""One round of the interleaved speed comparison in BENCHMARKS.md ("Stop 27"): the whole
``aogpu.bake(path, resolution=r, **config)`` from the file on one context, hot (one warm-up,
then the median of 5), for every shared mesh at 64^3 and 32^3 and every named config. Prints
one JSON object: the renderer and ``{"MESH RES LABEL": ms}``.

Run it with whichever aogpu is on ``PYTHONPATH`` (a worktree of an older commit takes its own
process), from outside the checkout, and alternate the processes round by round::

    PYTHONPATH=/tmp/at-filing python benchmarks/round.py '{"filing": {}}'
    PYTHONPATH=. python benchmarks/round.py '{"bands": {"propagation": "solid-angle"}}'

The configs must be keywords the aogpu on the path takes.
"""

import json
import statistics
import sys
import time
from pathlib import Path

import aogpu

MESHES = Path(__file__).resolve().parent.parent.parent / "shared" / "meshes"


def main(configs: dict) -> dict:
    ctx = aogpu.Context()
    times = {}
    for res in (64, 32):
        for name in ("spot", "plant2", "teapot", "fandisk", "stanford-bunny"):
            path = MESHES / f"{name}.obj"
            for label, config in configs.items():
                aogpu.bake(path, resolution=res, context=ctx, **config)
                runs = []
                for _ in range(5):
                    start = time.perf_counter()
                    aogpu.bake(path, resolution=res, context=ctx, **config)
                    runs.append((time.perf_counter() - start) * 1e3)
                times[f"{name} {res} {label}"] = statistics.median(runs)
    renderer = getattr(ctx, "renderer", None) or ctx.gl.info["GL_RENDERER"]
    return {"renderer": renderer, "times": times}


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))))
