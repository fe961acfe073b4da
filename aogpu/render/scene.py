"""What the offscreen renderer draws: meshes with their AO volumes and model matrices, a ground
plane, a camera and the lights. World space is y-up; the ground is the plane y = height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np

from ..errors import SceneError
from ..mesh import Mesh
from ..volume import AOVolume
from .transforms import (look_at, orthographic, perspective, rotation, similarity_scale,
                         transform_points, translation, up_rotation)


@dataclass
class Camera:
    """A pinhole (or, with ``ortho_half_height``, orthographic) camera in world space."""

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_y: float = 30.0                         # degrees, perspective only
    near: float = 0.01
    far: float = 100.0
    ortho_half_height: Optional[float] = None   # world units; set for an orthographic camera

    def view(self) -> np.ndarray:
        return look_at(self.eye, self.target, self.up)

    def projection(self, aspect: float) -> np.ndarray:
        if self.ortho_half_height is not None:
            return orthographic(self.ortho_half_height, aspect, self.near, self.far)
        return perspective(self.fov_y, aspect, self.near, self.far)

    def transformed(self, m: np.ndarray) -> "Camera":
        """The same camera moved by a rigid world transform ``m`` (4, 4)."""
        return replace(self, eye=transform_points(m, self.eye)[0], target=transform_points(m, self.target)[0],
                       up=m[:3, :3] @ np.asarray(self.up, dtype=np.float64))

    @classmethod
    def orbit(cls, target: Sequence[float], radius: float, azimuth: float = 35.0,
              elevation: float = 25.0, distance: float = 1.0, fov_y: float = 30.0) -> "Camera":
        """Look at ``target`` from ``azimuth`` (degrees about +y, 0 = from +z) and
        ``elevation`` (degrees above the ground plane), far enough that a sphere of ``radius``
        fills the view, times ``distance``."""
        if not radius > 0.0:
            raise SceneError(f"camera radius must be > 0, got {radius}")
        if not distance > 0.0:
            raise SceneError(f"camera distance must be > 0, got {distance}")
        if not -89.0 <= elevation <= 89.0:
            raise SceneError(f"camera elevation must be within [-89, 89] degrees, got {elevation}")
        if not 1.0 <= fov_y <= 150.0:
            raise SceneError(f"camera field of view must be within [1, 150] degrees, got {fov_y}")
        a, e = math.radians(azimuth), math.radians(elevation)
        d = distance * radius / math.sin(math.radians(fov_y) / 2.0)
        direction = np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])
        target = np.asarray(target, dtype=np.float64)
        return cls(eye=target + d * direction, target=target, fov_y=fov_y,
                   near=max(d - 4.0 * radius, d * 1e-3), far=d + 8.0 * radius)

    @classmethod
    def framing(cls, bounds: np.ndarray, aspect: float, azimuth: float = 35.0, elevation: float = 25.0,
                distance: float = 1.0, fov_y: float = 30.0) -> "Camera":
        """Like :meth:`orbit`, aimed at the box ``bounds`` (2, 3) from just far enough that
        all its corners fit an image of ``aspect`` (width / height), times ``distance``."""
        bounds = np.asarray(bounds, dtype=np.float64)
        centre = bounds.mean(axis=0)
        radius = float(np.linalg.norm(bounds[1] - bounds[0]) / 2) or 1.0
        probe = cls.orbit(centre, radius, azimuth, elevation, 1.0, fov_y)
        view = probe.view()
        corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
        rel = (corners - centre) @ view[:3, :3].T                 # camera axes: right, up, back
        tan_y = math.tan(math.radians(fov_y) / 2.0)
        needed = np.maximum(np.abs(rel[:, 0]) / (tan_y * aspect), np.abs(rel[:, 1]) / tan_y) + rel[:, 2]
        d = float(needed.max()) * distance
        scale = d * math.sin(math.radians(fov_y) / 2.0) / radius   # orbit's distance factor
        return cls.orbit(centre, radius, azimuth, elevation, scale, fov_y)


@dataclass
class Lights:
    """Ambient sky light and one key light (linear RGB)."""

    ambient: Sequence[float] = (0.50, 0.53, 0.58)
    key_color: Sequence[float] = (0.62, 0.58, 0.52)
    key_direction: Sequence[float] = (0.45, 0.8, 0.4)  # toward the light, world space

    def direction(self) -> np.ndarray:
        d = np.asarray(self.key_direction, dtype=np.float64)
        length = np.linalg.norm(d)
        if not length > 0.0:
            raise SceneError("key light direction is a zero vector")
        return d / length

    def transformed(self, m: np.ndarray) -> "Lights":
        return replace(self, key_direction=tuple(m[:3, :3] @ self.direction()))


@dataclass
class Ground:
    """The receiver plane y = ``height``, a square of half side ``half_size`` centred on
    ``center`` (x, z)."""

    height: float = 0.0
    half_size: float = 10.0
    center: Sequence[float] = (0.0, 0.0)
    albedo: Sequence[float] = (0.78, 0.78, 0.76)


@dataclass
class SceneObject:
    """A mesh placed by ``model`` (mesh to world: rotation, uniform scale, translation).

    ``volume`` (baked in the mesh's own coordinates) darkens every receiver it covers, this
    mesh included; ``visible=False`` keeps the volume but skips drawing the mesh.
    """

    mesh: Mesh
    volume: Optional[AOVolume] = None
    model: np.ndarray = field(default_factory=lambda: np.eye(4))
    albedo: Sequence[float] = (0.82, 0.62, 0.46)
    visible: bool = True

    def __post_init__(self) -> None:
        self.model = np.asarray(self.model, dtype=np.float64)
        similarity_scale(self.model)  # raises SceneError for shear/non-uniform scale

    def world_to_volume(self) -> np.ndarray:
        if self.volume is None:
            raise SceneError("this object has no AO volume")
        return self.volume.world_to_volume(self.model)

    def moved(self, m: np.ndarray) -> "SceneObject":
        """The same object and volume under the extra world transform ``m`` (no re-bake)."""
        return replace(self, model=np.asarray(m, dtype=np.float64) @ self.model)

    def world_bounds(self) -> np.ndarray:
        """(2, 3) box of the transformed mesh."""
        p = transform_points(self.model, self.mesh.vertices[np.unique(self.mesh.faces)])
        return np.stack([p.min(axis=0), p.max(axis=0)])


@dataclass
class Scene:
    objects: list
    camera: Camera
    lights: Lights = field(default_factory=Lights)
    ground: Optional[Ground] = field(default_factory=Ground)
    background: Sequence[float] = (0.93, 0.94, 0.96)  # display values, not linear

    @property
    def volumes(self) -> list:
        return [o for o in self.objects if o.volume is not None]

    def transformed(self, m: np.ndarray) -> "Scene":
        """Objects, camera and key light moved by a rigid world transform ``m``; the ground
        stays (rotations about +y and moves within the plane leave it as it is)."""
        return replace(self, objects=[o.moved(m) for o in self.objects],
                       camera=self.camera.transformed(m), lights=self.lights.transformed(m))


def placement(mesh: Mesh, up: str, scale: float = 1.0) -> np.ndarray:
    """Model matrix standing ``mesh`` on the ground: its ``up`` axis to world +y, its lowest
    point at y = 0 and its box centred on x = z = 0, scaled by ``scale``."""
    rot = up_rotation(up)
    p = transform_points(rot, mesh.vertices[np.unique(mesh.faces)])
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
    return np.diag([scale, scale, scale, 1.0]) @ translation(-centre) @ rot


def turn_about_up(degrees: float, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) rotation by ``degrees`` about the world up axis through ``pivot``."""
    pivot = np.asarray(pivot, dtype=np.float64)
    return translation(pivot) @ rotation((0, 1, 0), degrees) @ translation(-pivot)


def drawn_albedo(volume: Optional[AOVolume], default: Sequence[float]) -> tuple:
    """The colour to draw (and bounce) an object in: its volume's albedo when the bake had one
    of its own (the ``albedo`` option or the mesh's colours), else ``default``."""
    if volume is not None and volume.settings.get("albedo_source", "default") != "default":
        return volume.albedo
    return tuple(default)
