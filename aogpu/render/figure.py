"""The paper's figure as a picture: model, a slice of its occlusion field, the evaluated AO
term, and the scene without and with AO, side by side (Willmott 2013, title figure)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .. import evaluate
from ..errors import SceneError
from ..mesh import Mesh
from ..volume import AOVolume
from .geometry import choose_up
from .renderer import Renderer, to_uint8
from .scene import Camera, Ground, Scene, SceneObject, placement
from .transforms import UP_AXES, transform_points

PANELS = ("model", "occlusion field W (slice)", "AO term", "without AO", "with AO")


@dataclass
class View:
    """How the standard scene is framed. Angles in degrees; ``distance`` scales the distance
    at which the model's box just fits the panel; ``up`` is a mesh axis or ``auto``."""

    azimuth: float = 35.0
    elevation: float = 25.0
    distance: float = 1.0
    fov_y: float = 30.0
    up: str = "auto"


def standard_scene(mesh: Mesh, volume: Optional[AOVolume], view: View = View(),
                   aspect: float = 4.0 / 3.0) -> tuple[Scene, str]:
    """One object standing on a ground plane, lit and framed by ``view``; returns the scene
    and the up axis used (``auto`` resolved by :func:`aogpu.render.geometry.choose_up`)."""
    up = choose_up(mesh) if view.up == "auto" else view.up
    if up not in UP_AXES:
        raise SceneError(f"up must be auto or one of {', '.join(UP_AXES)}, not {view.up!r}")
    obj = SceneObject(mesh, volume, placement(mesh, up))
    lo, hi = obj.world_bounds()
    radius = float(np.linalg.norm(hi - lo) / 2)
    centre = (lo + hi) / 2
    camera = Camera.framing(np.stack([lo, hi]), aspect, view.azimuth, view.elevation, view.distance,
                            view.fov_y)
    camera.far = camera.far + 60.0 * radius
    ground = Ground(height=0.0, half_size=40.0 * radius, center=(centre[0], centre[2]))
    return Scene([obj], camera, ground=ground), up


#: Colour ramp of the field slice: W = 0 (white) to W >= FIELD_RAMP_TOP (dark blue).
_RAMP = np.array([[1.00, 1.00, 1.00], [0.80, 0.88, 0.96], [0.45, 0.62, 0.85], [0.15, 0.30, 0.62],
                  [0.05, 0.08, 0.30]])
FIELD_RAMP_TOP = 0.5


def _ramp(w: np.ndarray) -> np.ndarray:
    t = np.clip(w / FIELD_RAMP_TOP, 0.0, 1.0) * (len(_RAMP) - 1)
    i = np.minimum(t.astype(int), len(_RAMP) - 2)
    f = (t - i)[:, None]
    return _RAMP[i] * (1 - f) + _RAMP[i + 1] * f


def field_slice(obj: SceneObject, camera: Camera, size: tuple[int, int],
                background=(255, 255, 255), arrow_spacing: int = 0) -> np.ndarray:
    """(H, W, 3) uint8 picture of the occlusion field on the vertical plane through the
    volume's centre that faces ``camera``: W as a white-to-blue ramp (dark blue at W >= 0.5),
    short red strokes pointing toward the occluders (length by directionality), the volume's
    box in grey and the mesh's cut in black."""
    volume = obj.volume
    if volume is None:
        raise SceneError("the object has no volume to slice")
    width, height = size
    centre, right, up, scale, uvw, inside = _slice_plane(obj, camera, size)
    dsa = evaluate.sample_trilinear(volume.data, uvw[inside])
    out = np.empty((width * height, 3), np.uint8)
    out[:] = background
    out[inside] = np.rint(_ramp(dsa[:, 3]) * 255)
    img = Image.fromarray(out.reshape(height, width, 3))
    draw = ImageDraw.Draw(img)

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.stack([((p - centre) @ right) / scale + width / 2,
                         height / 2 - ((p - centre) @ up) / scale], axis=-1)

    # Where the slice plane leaves the box (the volume's extent on this plane).
    mask = inside.reshape(height, width)
    edge = mask & ~(np.roll(mask, 1, 0) & np.roll(mask, -1, 0) & np.roll(mask, 1, 1) & np.roll(mask, -1, 1))
    arr = np.asarray(img).copy()
    arr[edge] = (150, 150, 150)
    img = Image.fromarray(arr)
    draw = ImageDraw.Draw(img)
    # Direction strokes on a grid, in the plane: from each sample toward the occluders.
    spacing = arrow_spacing or max(8, width // 20)
    rot = obj.model[:3, :3] / np.cbrt(np.linalg.det(obj.model[:3, :3]))
    for py in range(spacing // 2, height, spacing):
        for px in range(spacing // 2, width, spacing):
            k = py * width + px
            if not inside[k]:
                continue
            d = evaluate.sample_trilinear(volume.data, uvw[k:k + 1])[0]
            if d[3] < 0.02:
                continue
            direction = rot @ d[:3] / d[3]                       # |.| = directionality <= 1
            tip = np.array([direction @ right, -(direction @ up)]) * spacing * 0.45
            draw.line([(px, py), (px + tip[0], py + tip[1])], fill=(200, 40, 30), width=1)
    # The mesh's cut by the plane.
    tri = transform_points(obj.model, obj.mesh.triangles.reshape(-1, 3)).reshape(-1, 3, 3)
    for a, b in to_px(_plane_cut(tri, centre, np.cross(right, up))):
        draw.line([tuple(a), tuple(b)], fill=(0, 0, 0), width=1)
    return np.asarray(img)


def _slice_plane(obj: SceneObject, camera: Camera, size: tuple[int, int]):
    """The vertical plane through the volume's centre facing ``camera``, framed to ``size``:
    centre, right, up (world), world units per pixel, every pixel's uvw and whether it lies
    in the volume's box."""
    volume = obj.volume
    width, height = size
    corners = np.array([[x, y, z] for x in volume.bounds[:, 0] for y in volume.bounds[:, 1]
                        for z in volume.bounds[:, 2]])
    world = transform_points(obj.model, corners)
    centre = world.mean(axis=0)
    forward = np.asarray(camera.target, float) - np.asarray(camera.eye, float)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.array([0.0, 1.0, 0.0])
    # Frame the box's projection on the plane, keeping the aspect of the panel.
    u = (world - centre) @ right
    v = (world - centre) @ up
    scale = max(np.abs(u).max() / width, np.abs(v).max() / height) * 2.0 * 1.15
    xs = (np.arange(width) + 0.5 - width / 2) * scale
    ys = (height / 2 - np.arange(height) - 0.5) * scale
    gu, gv = np.meshgrid(xs, ys)
    points = centre + gu.reshape(-1, 1) * right + gv.reshape(-1, 1) * up
    uvw = transform_points(obj.world_to_volume(), points)
    inside = np.all((uvw >= 0) & (uvw <= 1), axis=1)
    return centre, right, up, scale, uvw, inside


def distance_slice(obj: SceneObject, camera: Camera, size: tuple[int, int],
                   background=(255, 255, 255)) -> np.ndarray:
    """(H, W, 3) uint8 picture of the distance field on the same plane as :func:`field_slice`:
    outside in blue, inside (a closed mesh's negative values) in orange, both lighter with
    distance, a dark contour every two cells, and the mesh's cut in black."""
    volume = obj.volume
    if volume is None or volume.distance is None:
        raise SceneError("the object has no distance field to slice (bake with distance=True)")
    width, height = size
    centre, right, up, scale, uvw, inside = _slice_plane(obj, camera, size)
    d = evaluate.sample_trilinear(volume.distance[..., None], uvw[inside])[:, 0]
    cell = float(np.min(volume.grid.cell_size))
    extent = float(np.abs(volume.distance).max()) or 1.0
    t = np.clip(np.abs(d) / extent, 0.0, 1.0)[:, None] ** 0.6
    outside_c = np.array([0.10, 0.25, 0.60]) * (1 - t) + np.array([0.88, 0.93, 1.0]) * t
    inside_c = np.array([0.65, 0.25, 0.05]) * (1 - t) + np.array([1.0, 0.90, 0.75]) * t
    colour = np.where((d < 0)[:, None], inside_c, outside_c)
    # A contour every two cells: darken where |d| is near a multiple of two cells.
    phase = np.abs(d / (2.0 * cell))
    near = np.abs(phase - np.round(phase)) < 0.04
    colour[near] *= 0.6
    out = np.empty((width * height, 3), np.uint8)
    out[:] = background
    out[inside] = np.rint(colour * 255)
    img = Image.fromarray(out.reshape(height, width, 3))
    draw = ImageDraw.Draw(img)

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.stack([((p - centre) @ right) / scale + width / 2,
                         height / 2 - ((p - centre) @ up) / scale], axis=-1)

    tri = transform_points(obj.model, obj.mesh.triangles.reshape(-1, 3)).reshape(-1, 3, 3)
    for a, b in to_px(_plane_cut(tri, centre, np.cross(right, up))):
        draw.line([tuple(a), tuple(b)], fill=(0, 0, 0), width=1)
    return np.asarray(img)


DISTANCE_PANELS = ("occlusion field W (slice)", "distance field (slice)", "with AO",
                   "with AO + distance-field shadow")


def distance_figure(mesh: Mesh, volume: AOVolume, renderer: Renderer, view: View = View(),
                    form_factor: str = "exact", labels: bool = True) -> tuple[Image.Image, str]:
    """Four panels: the occlusion and distance slices, the scene with AO, and with AO and
    the key light's soft shadow sphere-traced through the field; returns image and up axis."""
    scene, up = standard_scene(mesh, volume, view, renderer.size[0] / renderer.size[1])
    obj = scene.objects[0]
    panels = [
        field_slice(obj, scene.camera, renderer.size),
        distance_slice(obj, scene.camera, renderer.size),
        to_uint8(renderer.render(scene, ao=True, form_factor=form_factor)),
        to_uint8(renderer.render(scene, ao=True, form_factor=form_factor, shadows=True)),
    ]
    return _compose(panels, renderer.size, DISTANCE_PANELS if labels else None), up


def _compose(panels: list, size: tuple[int, int], titles, fills: Optional[Sequence[tuple]] = None) -> Image.Image:
    """Panels (H, W, 3) uint8 side by side with a gap; ``titles`` drawn top left of each, in
    ``fills`` (default dark grey)."""
    width, height = size
    gap = max(2, width // 80)
    canvas = Image.new("RGB", (len(panels) * width + (len(panels) - 1) * gap, height), (255, 255, 255))
    for i, panel in enumerate(panels):
        canvas.paste(Image.fromarray(panel), (i * (width + gap), 0))
    if titles:
        draw = ImageDraw.Draw(canvas)
        font = ImageFont.load_default(size=max(10, height // 18))
        for i, text in enumerate(titles):
            draw.text((i * (width + gap) + 6, 4), text, fill=fills[i] if fills else (40, 40, 40), font=font)
    return canvas


def _plane_cut(tri: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Segments (K, 2, 3) where triangles (F, 3, 3) cross the plane through ``origin``."""
    d = (tri - origin) @ normal
    crosses = (d.min(axis=1) < 0) & (d.max(axis=1) > 0)
    tri, d = tri[crosses], d[crosses]
    segs = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        da, db = d[:, a], d[:, b]
        hit = (da < 0) != (db < 0)
        t = np.where(hit, da / np.where(hit, da - db, 1.0), 0.0)
        segs.append((tri[:, a] + t[:, None] * (tri[:, b] - tri[:, a]), hit))
    pts, hits = zip(*segs)
    pts, hits = np.stack(pts, axis=1), np.stack(hits, axis=1)        # (K, 3, 3), (K, 3)
    order = np.argsort(~hits, axis=1, kind="stable")[:, :2]          # the two crossed edges
    return np.take_along_axis(pts, order[:, :, None], axis=1)


def figure(mesh: Mesh, volume: AOVolume, renderer: Renderer, view: View = View(),
           form_factor: str = "exact", labels: bool = True) -> tuple[Image.Image, str]:
    """The five panels side by side, each ``renderer.size``; returns the image and the up axis."""
    scene, up = standard_scene(mesh, volume, view, renderer.size[0] / renderer.size[1])
    obj = scene.objects[0]
    model_only = Scene(scene.objects, scene.camera, scene.lights, ground=None, background=scene.background)
    panels = [
        to_uint8(renderer.render(model_only, ao=False)),
        field_slice(obj, scene.camera, renderer.size),
        to_uint8(renderer.render(scene, output="ao", form_factor=form_factor)),
        to_uint8(renderer.render(scene, ao=False)),
        to_uint8(renderer.render(scene, ao=True, form_factor=form_factor)),
    ]
    return _compose(panels, renderer.size, PANELS if labels else None), up


BOUNCE_PANELS = ("with AO", "with AO + bounce", "bounce light")


def bounce_figure(mesh: Mesh, volume: AOVolume, renderer: Renderer, view: View = View(),
                  albedo: Optional[tuple] = None, form_factor: str = "exact", labels: bool = True,
                  bounce_gain: float = 4.0) -> tuple[Image.Image, str]:
    """The same scene without and with the first bounce, and the bounce light alone (times
    ``bounce_gain``, linear), each ``renderer.size``; the model drawn (and reflecting)
    with ``albedo`` (linear RGB; None: the renderer's default). Returns the image and the up axis."""
    scene, up = standard_scene(mesh, volume, view, renderer.size[0] / renderer.size[1])
    if albedo is not None:
        scene.objects[0].albedo = tuple(float(v) for v in albedo)
    light = renderer.render(scene, output="bounce", form_factor=form_factor, bounce=True)[..., :3]
    panels = [
        to_uint8(renderer.render(scene, ao=True, form_factor=form_factor)),
        to_uint8(renderer.render(scene, ao=True, form_factor=form_factor, bounce=True)),
        to_uint8(np.clip(light * bounce_gain, 0.0, 1.0)),
    ]
    names = BOUNCE_PANELS[:2] + (f"{BOUNCE_PANELS[2]} x{bounce_gain:g}",)
    fills = [(40, 40, 40), (40, 40, 40), (220, 220, 220)]  # light text on the dark bounce panel
    return _compose(panels, renderer.size, names if labels else None, fills), up
