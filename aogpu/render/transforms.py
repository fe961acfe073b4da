"""4x4 transforms for the renderer, column-vector convention (``p_world = M @ p_mesh``).

All matrices are float64 numpy arrays; upload them to GL with :func:`gl_bytes`, which writes
the column-major layout GLSL expects. The renderer's world is y-up (see :func:`up_rotation`).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import SceneError

#: Names of the up axes :func:`up_rotation` accepts.
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")


def translation(offset: Sequence[float]) -> np.ndarray:
    """(4, 4) translation by ``offset`` (3,)."""
    m = np.eye(4)
    m[:3, 3] = np.asarray(offset, dtype=np.float64)
    return m


def scaling(factor: float) -> np.ndarray:
    """(4, 4) uniform scale (the only scale ``aoVolumeOcclusion`` supports)."""
    m = np.eye(4)
    m[:3, :3] *= float(factor)
    return m


def rotation(axis: Sequence[float], degrees: float) -> np.ndarray:
    """(4, 4) right-handed rotation by ``degrees`` about ``axis`` (3,)."""
    a = np.asarray(axis, dtype=np.float64)
    length = np.linalg.norm(a)
    if not length > 0.0:
        raise SceneError("rotation axis is a zero vector; give a direction such as (0, 1, 0)")
    x, y, z = a / length
    t = math.radians(degrees)
    c, s = math.cos(t), math.sin(t)
    k = 1.0 - c
    m = np.eye(4)
    m[:3, :3] = [[c + x * x * k, x * y * k - z * s, x * z * k + y * s],
                 [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
                 [z * x * k - y * s, z * y * k + x * s, c + z * z * k]]
    return m


def up_rotation(up: str) -> np.ndarray:
    """(4, 4) rotation taking the mesh axis ``up`` (one of :data:`UP_AXES`) to world +y."""
    turns = {
        "y": ((1, 0, 0), 0.0),
        "-y": ((1, 0, 0), 180.0),
        "z": ((1, 0, 0), -90.0),
        "-z": ((1, 0, 0), 90.0),
        "x": ((0, 0, 1), 90.0),
        "-x": ((0, 0, 1), -90.0),
    }
    if up not in turns:
        raise SceneError(f"up axis must be one of {', '.join(UP_AXES)} or auto, not {up!r}")
    m = rotation(*turns[up])
    return np.round(m, 12)  # exact 0/1 entries, so axis-aligned boxes stay axis-aligned


def similarity_scale(model: np.ndarray, tol: float = 1e-6) -> float:
    """The uniform scale of ``model`` (4, 4); :class:`SceneError` unless its 3x3 part is a
    rotation times a positive uniform scale (what the AO volume's normal transform needs)."""
    m = np.asarray(model, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise SceneError(f"a model matrix must be a finite (4, 4) array, got shape {m.shape}")
    if not np.allclose(m[3], [0, 0, 0, 1], atol=tol):
        raise SceneError("a model matrix must be affine (last row 0, 0, 0, 1), not a projection")
    lin = m[:3, :3]
    scale = abs(np.linalg.det(lin)) ** (1.0 / 3.0)
    if not scale > 0.0 or np.linalg.det(lin) < 0.0:
        raise SceneError("a model matrix must not be singular or mirror the object (det <= 0)")
    if not np.allclose(lin.T @ lin / scale**2, np.eye(3), atol=max(tol, 1e-9) * 10):
        raise SceneError(
            "a model matrix may only rotate, translate and scale uniformly: non-uniform scale "
            "or shear would bend the occlusion directions; bake the scaled mesh instead"
        )
    return float(scale)


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0, 1, 0)) -> np.ndarray:
    """(4, 4) view matrix: world to camera space, camera looking down -z."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    if not np.linalg.norm(f) > 0.0:
        raise SceneError("camera eye and target coincide; move the eye away from the target")
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    if not np.linalg.norm(s) > 1e-9:
        raise SceneError("camera looks straight along its up vector; change the elevation or up")
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL perspective projection (clip z in [-w, w])."""
    f = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL orthographic projection of a view ``2 * half_height`` tall."""
    m = np.eye(4)
    m[0, 0] = 1.0 / (half_height * aspect)
    m[1, 1] = 1.0 / half_height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def transform_points(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply an affine (4, 4) ``m`` to ``points`` (N, 3)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def gl_bytes(m: np.ndarray) -> bytes:
    """A matrix as the float32 column-major bytes a GLSL ``mat4``/``mat3`` uniform expects."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()
