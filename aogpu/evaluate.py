"""The AO term of a volume at surface points: the numpy mirror of ``shaders/lib/ao_volume.glsl``.

Every function here follows its GLSL namesake line by line (same branches, same guards), so
``AOVolume.occlusion`` and a renderer agree; a GPU test holds them within 1e-5.
"""

from __future__ import annotations

import numpy as np


def small_cap_form_factor(cos_theta: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """Horizon-clipped form factor of caps of half-angle alpha <= pi/2 (``cos_alpha >= 0``)."""
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    cos_alpha = np.asarray(cos_alpha, dtype=np.float64)
    sin2_alpha = np.maximum(1.0 - cos_alpha * cos_alpha, 0.0)
    sin_alpha = np.sqrt(sin2_alpha)
    above = cos_theta >= sin_alpha
    below = cos_theta <= -sin_alpha
    with np.errstate(divide="ignore", invalid="ignore"):
        sin_theta = np.sqrt(np.maximum(1.0 - cos_theta * cos_theta, 1e-12))
        x = cos_alpha / sin_alpha
        y = np.clip(-x * cos_theta / sin_theta, -1.0, 1.0)
        sqrt_y = np.sqrt(1.0 - y * y)
        sin_theta_sqrt_y = sin_theta * sqrt_y
        ff = (cos_theta * np.arctan2(sqrt_y, y) - x * sin_theta_sqrt_y) * sin2_alpha + np.arctan2(sin_theta_sqrt_y, x)
        partial = np.clip(ff / np.pi, 0.0, 1.0)
    return np.where(above, cos_theta * sin2_alpha, np.where(below, 0.0, partial))


def cap_form_factor(cos_theta: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """Horizon-clipped form factor of any cap; caps above a hemisphere use the complement."""
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    cos_alpha = np.asarray(cos_alpha, dtype=np.float64)
    small = cos_alpha >= 0.0
    return np.where(
        small,
        small_cap_form_factor(cos_theta, np.where(small, cos_alpha, 0.0)),
        1.0 - small_cap_form_factor(-cos_theta, np.where(small, 0.0, -cos_alpha)),
    )


def directed_occlusion(dsa: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Occlusion (N,) of directed solid angles ``dsa`` (N, 4) seen along ``normals`` (N, 3)."""
    dsa = np.asarray(dsa, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    w = np.clip(dsa[..., 3], 0.0, 1.0)
    length = np.linalg.norm(dsa[..., :3], axis=-1)
    nlen = np.linalg.norm(n, axis=-1)
    degenerate = (length <= 0.0) | (nlen <= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        directionality = np.minimum(np.where(w > 0, length / w, 0.0), 1.0)
        cos_theta = np.clip(np.sum(dsa[..., :3] * n, axis=-1) / (length * nlen), -1.0, 1.0)
    cos_theta = np.where(degenerate, 0.0, cos_theta)
    cap = cap_form_factor(cos_theta, 1.0 - 2.0 * w)
    mixed = w + (cap - w) * directionality
    return np.where(w <= 0.0, 0.0, np.where(degenerate, w, mixed))


def sample_trilinear(data: np.ndarray, uvw: np.ndarray) -> np.ndarray:
    """GL_LINEAR / CLAMP_TO_EDGE sampling of ``data`` (nz, ny, nx, C) at ``uvw`` (N, 3) in [0, 1]."""
    data = np.asarray(data, dtype=np.float64)
    nz, ny, nx = data.shape[:3]
    size = np.array([nx, ny, nz], dtype=np.float64)
    t = np.asarray(uvw, dtype=np.float64) * size - 0.5
    i0 = np.floor(t)
    f = t - i0
    i0 = i0.astype(np.int64)
    out = np.zeros((len(t), data.shape[3]), dtype=np.float64)
    limit = np.array([nx - 1, ny - 1, nz - 1])
    for corner in range(8):
        step = np.array([(corner >> a) & 1 for a in range(3)])
        idx = np.clip(i0 + step, 0, limit)
        weight = np.prod(np.where(step == 1, f, 1.0 - f), axis=1)
        out += weight[:, None] * data[idx[:, 2], idx[:, 1], idx[:, 0]]
    return out


def volume_occlusion(data: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                     normals: np.ndarray) -> np.ndarray:
    """AO term (N,) at ``points`` (N, 3) with ``normals`` (N, 3), both in mesh coordinates.

    ``data`` is a volume's (nz, ny, nx, 4) array and ``bounds`` its (2, 3) box; points outside
    the box get 0, like ``aoVolumeOcclusionLocal``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(points) != len(normals):
        raise ValueError(f"points and normals differ in length: {len(points)} vs {len(normals)}")
    bounds = np.asarray(bounds, dtype=np.float64)
    uvw = (points - bounds[0]) / (bounds[1] - bounds[0])
    inside = np.all((uvw >= 0.0) & (uvw <= 1.0), axis=1)
    out = np.zeros(len(points), dtype=np.float64)
    if inside.any():
        out[inside] = directed_occlusion(sample_trilinear(data, uvw[inside]), normals[inside])
    return out
