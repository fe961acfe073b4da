"""Which receivers one bake gets worse than another (BENCHMARKS.md, "Stop 28"): the
``aogpu bench accuracy`` receivers of one class, their truth, both estimates, and the 8 cells
the worst one reads (``D_hat`` and ``W`` in each bake). Run from the checkout's root::

    python benchmarks/compare_receivers.py teapot 64 visibility-finer visibility-finer-own

The compositions are the solid-angle propagation's (``aogpu.solid_angle.COMPOSITIONS``).
"""

import argparse
from pathlib import Path

import numpy as np

import aogpu
from aogpu.bench.accuracy import MESH_UP, evaluations
from aogpu.groundtruth import ground_truth
from aogpu.mesh import load_mesh

MESHES = Path(__file__).resolve().parent.parent.parent / "shared" / "meshes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh")
    parser.add_argument("resolution", type=int)
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--receivers", default="surface", choices=("ground", "surface", "air"))
    parser.add_argument("--worst", type=int, default=10)
    args = parser.parse_args()
    mesh = load_mesh(MESHES / f"{args.mesh}.obj")
    truth = ground_truth(mesh, MESH_UP[mesh.name]).classes[args.receivers]
    evaluate = evaluations()["exact"]
    volumes = [aogpu.bake(mesh, args.resolution, propagation="solid-angle", composition=c)
               for c in (args.before, args.after)]
    before, after = (evaluate(v, truth.points, truth.normals, 0.0) for v in volumes)
    print(f"{args.receivers} RMSE: {args.before} {np.sqrt(np.mean((before - truth.ao) ** 2)):.4f}, "
          f"{args.after} {np.sqrt(np.mean((after - truth.ao) ** 2)):.4f}")
    grown = (after - truth.ao) ** 2 - (before - truth.ao) ** 2
    grid = volumes[0].grid
    print("| receiver | truth | before | after | normal | grid coordinates |")
    print("|---:|---:|---:|---:|---|---|")
    worst = np.argsort(-grown)[:args.worst]
    for i in worst:
        at = (truth.points[i] - grid.bounds[0]) / grid.cell_size
        print(f"| {i} | {truth.ao[i]:.3f} | {before[i]:.3f} | {after[i]:.3f} | "
              f"{[round(float(u), 2) for u in truth.normals[i]]} | {[round(float(u), 2) for u in at]} |")
    i = worst[0]
    # The trilinear lookup's 8 cells (clamped at the grid's edges, as the sampler is).
    corner = np.floor((truth.points[i] - grid.bounds[0]) / grid.cell_size - 0.5).astype(int)
    corner = np.clip(corner, 0, np.array(grid.resolution) - 2)
    print(f"\nThe cells receiver {i} reads (x, y, z): D_hat and W, before -> after")
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                x, y, z = corner + (dx, dy, dz)
                cells = [v.data[z, y, x] for v in volumes]
                text = []
                for c in cells:
                    unit = c[:3].astype(np.float64) / max(float(np.linalg.norm(c[:3])), 1e-9)
                    text.append(f"{[round(float(u), 2) for u in unit]} {c[3]:.3f}")
                print(f"  ({x}, {y}, {z}): {text[0]} -> {text[1]}")


if __name__ == "__main__":
    main()
