"""The embedded default model: built procedurally, so the package ships no mesh files."""

from __future__ import annotations

import numpy as np
import trimesh


def demo_model() -> trimesh.Trimesh:
    """A small still life standing on y = 0 (y up): a slab, a column, a ball and an arch.

    About 2k triangles, 2.1 x 1.2 x 1.0 units. Built from trimesh primitives; deterministic.
    """
    parts = []
    slab = trimesh.creation.box(extents=(1.6, 0.12, 1.0))
    slab.apply_translation((0.0, 0.06, 0.0))
    parts.append(slab)
    column = trimesh.creation.cylinder(radius=0.14, height=1.1, sections=32)
    column.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    column.apply_translation((-0.45, 0.12 + 0.55, -0.15))
    parts.append(column)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.28)
    ball.apply_translation((0.35, 0.12 + 0.28, 0.15))
    parts.append(ball)
    arch = trimesh.creation.torus(major_radius=0.42, minor_radius=0.07, major_sections=48,
                                  minor_sections=12)
    # Stand the torus upright, half sunk into the floor, so it forms an arch beside the slab.
    arch.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    arch.apply_translation((1.2, 0.0, 0.0))
    # Keep only the half above the floor.
    keep = arch.triangles_center[:, 1] > 0.0
    arch.update_faces(keep)
    arch.remove_unreferenced_vertices()
    parts.append(arch)
    return trimesh.util.concatenate(parts)
