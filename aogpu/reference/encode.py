"""Reference encoding of the 8 swept values of each cell as a directed solid angle."""

from __future__ import annotations

import numpy as np

from ..grid import DIRECTION_EPSILON, OCTANT_SIGNS


def encode(swept: np.ndarray) -> np.ndarray:
    """Swept (8, nz, ny, nx) to (nz, ny, nx, 4) float64 ``(D * W / max(|D|, eps), W)``.

    ``W`` is the mean of the 8 values and ``D = sum_o v_o * (-s_o)`` points toward the occluders.
    """
    v = np.asarray(swept, dtype=np.float64)
    w = v.mean(axis=0)
    d = -np.einsum("ozyx,oc->zyxc", v, OCTANT_SIGNS)
    length = np.linalg.norm(d, axis=-1)
    xyz = d * (w / np.maximum(length, DIRECTION_EPSILON))[..., None]
    return np.concatenate([xyz, w[..., None]], axis=-1)
