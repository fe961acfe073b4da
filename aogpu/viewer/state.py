"""The viewer's state: every interaction is a method here, and the window only maps input to
these methods. Nothing in this module touches a window or OpenGL, so tests drive it directly.

World space is the renderer's: y up, the ground the plane y = 0. Each object is scaled so its
largest side is 1 world unit (``OBJECT_SIZE``), stood on the ground by
:func:`aogpu.render.scene.placement`, then moved over the ground and turned about y; its volume
is baked in the mesh's own coordinates, so moving or turning it never re-bakes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..errors import AogpuError, SceneError
from ..grid import COMBINE_MODES, SWEEP_METHODS, VOXELIZE_METHODS, Grid
from ..mesh import Mesh, load_mesh
from ..options import BakeOptions
from ..render.geometry import choose_up
from ..render.scene import Camera, Ground, Scene, SceneObject, drawn_albedo, placement
from ..render.transforms import UP_AXES, rotation, transform_points, translation
from ..solid_angle import COMPOSITIONS
from ..volume import AOVolume

#: Resolutions the number keys 1-4 choose.
RESOLUTIONS = (16, 32, 64, 128)
#: What the I key cycles through: (``BakeOptions.propagation``, ``composition``).
SPREADS = tuple([("sweep", "bands")] + [("solid-angle", c) for c in COMPOSITIONS])
#: What the slice shows: nothing, W, the direction toward the occluders, one octant's swept value.
SLICE_MODES = ("off", "W", "direction", "octant")
#: World axes a slice can be perpendicular to (in the object's own frame, after its turn).
SLICE_AXES = ("x", "y", "z")
#: Largest side of every object in world units.
OBJECT_SIZE = 1.0
#: Gap between objects placed side by side, world units.
GAP = 0.25
#: Most objects (the renderer evaluates at most 8 volumes per draw).
MAX_OBJECTS = 8
#: Mesh files "load next" cycles through.
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Seconds a message (an error, a screenshot's path) stays on screen.
MESSAGE_SECONDS = 8.0
#: Slice sweep speed in box fractions per second when it moves by itself.
SLICE_SPEED = 0.25


#: ``baker(mesh, settings, keep_octants) -> AOVolume`` with ``volume.timings`` in seconds.
Baker = Callable[[Mesh, BakeOptions, bool], AOVolume]
#: ``coverage(mesh, grid, settings) -> (covered, seed)``: (nz, ny, nx) bool cells the mesh meets
#: and (nz, ny, nx) float32 largest octant seed per cell (the bake's voxelise stage).
CoverageFn = Callable[[Mesh, Grid, BakeOptions], np.ndarray]


@dataclass
class ViewerObject:
    """One mesh in the viewer: where it stands, its volume and what was baked for it."""

    name: str
    mesh: Mesh
    up: str
    base: np.ndarray                      # (4, 4) mesh -> world, standing at the origin
    position: np.ndarray                  # (x, z) on the ground, world units
    yaw: float = 0.0                      # degrees about world +y through the object's centre
    volume: Optional[AOVolume] = None
    baked: Optional[BakeOptions] = None  # settings of ``volume``
    coverage: Optional[tuple] = None   # (covered, seed) on ``volume``'s grid, see CoverageFn
    path: Optional[Path] = None
    failed: Optional[BakeOptions] = None  # settings whose bake failed (not retried)

    @property
    def model(self) -> np.ndarray:
        """(4, 4) mesh -> world."""
        x, z = self.position
        return translation((x, 0.0, z)) @ rotation((0, 1, 0), self.yaw) @ self.base

    def footprint(self) -> float:
        """Half width along world x of the standing (unturned) object."""
        p = transform_points(self.base, self.mesh.bounds)
        return float(abs(p[1, 0] - p[0, 0]) / 2)


@dataclass
class OrbitView:
    """Orbit camera: looks at ``target`` from ``azimuth``/``elevation`` (degrees), at
    ``distance`` times the distance at which a sphere of ``radius`` fills the view."""

    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.4, 0.0]))
    radius: float = 1.0
    azimuth: float = 35.0
    elevation: float = 22.0
    distance: float = 1.25
    fov_y: float = 35.0

    def camera(self) -> Camera:
        cam = Camera.orbit(self.target, self.radius, self.azimuth, self.elevation, self.distance, self.fov_y)
        d = float(np.linalg.norm(cam.eye - cam.target))
        # The ground reaches far beyond the objects: keep it in the far plane.
        return replace(cam, near=max(d * 1e-2, 1e-3), far=d + 60.0 * self.radius)


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


class ViewerState:
    """Everything the viewer shows, and every action on it.

    ``baker`` and ``coverage_fn`` run on the GL thread when :meth:`process` is called
    between frames; the window's context is theirs to use. Without them (tests of pure
    logic) bakes stay pending.
    """

    def __init__(self, baker: Optional[Baker] = None, coverage_fn: Optional[CoverageFn] = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.baker = baker
        self.coverage_fn = coverage_fn
        self.clock = clock
        self.objects: list[ViewerObject] = []
        self.selected: Optional[int] = None
        self.settings = BakeOptions()  # the library's defaults
        self.view = OrbitView()
        self.ao = True
        self.ao_only = False
        self.bounce = False               # add the first bounce (lib/ao_bounce.glsl) to the ambient light
        self.shadows = False              # key light's soft shadow, sphere-traced through distance fields
        self.form_factor = "exact"        # the library's AO_FORM_FACTOR: exact or fast
        self.show_box = False
        self.slice_mode = "off"
        self.slice_axis = "x"
        self.slice_octant = 0
        self.slice_position = 0.5          # fraction of the volume's box along the axis
        self.slice_moving = True
        self._slice_direction = 1.0
        self.show_coverage = False
        self.show_help = True
        self.show_text = True
        self.messages: list[tuple[float, str, bool]] = []   # (time, text, is_error)
        self.last_bake: Optional[dict] = None               # name, settings, timings (s)
        self.bake_requested_at: Optional[float] = None      # when the pending change was asked for
        self.latencies: list[tuple[str, float]] = []        # (settings, seconds request -> on screen)
        self.screenshot_requested = False
        self.quit_requested = False
        self._drag: Optional[dict] = None
        self._load_cycle: Optional[Path] = None

    # -- objects ---------------------------------------------------------------------------
    def load_mesh(self, path: str | Path, up: str = "auto") -> bool:
        """Add the mesh at ``path`` to the right of the others and select it. A mesh that
        fails to load leaves everything as it was and shows its error; returns success."""
        path = Path(path)
        try:
            if len(self.objects) >= MAX_OBJECTS:
                raise SceneError(f"at most {MAX_OBJECTS} objects (each brings a volume); remove one first (Delete)")
            if up != "auto" and up not in UP_AXES:
                raise SceneError(f"up axis must be one of auto, {', '.join(UP_AXES)}, not {up!r}")
            mesh = load_mesh(path)
            self.add_mesh(mesh, up=up, name=path.name, path=path)
        except AogpuError as exc:
            self.error(f"{path.name}: {' '.join(str(exc).split())}")
            return False
        except Exception as exc:  # a loader crash must not take the viewer down
            self.error(f"{path.name}: could not load ({type(exc).__name__}: {exc})")
            return False
        self._load_cycle = path
        return True

    def add_mesh(self, mesh: Mesh, up: str = "auto", name: Optional[str] = None,
                 path: Optional[Path] = None) -> ViewerObject:
        """Add an already loaded mesh (see :meth:`load_mesh`) and select it."""
        if len(self.objects) >= MAX_OBJECTS:
            raise SceneError(f"at most {MAX_OBJECTS} objects (each brings a volume); remove one first (Delete)")
        up = choose_up(mesh) if up == "auto" else up
        standing = placement(mesh, up)
        extent = np.ptp(transform_points(standing, mesh.bounds), axis=0)
        base = placement(mesh, up, scale=OBJECT_SIZE / float(extent.max()))
        obj = ViewerObject(name or mesh.name, mesh, up, base, np.zeros(2), path=path)
        if self.objects:
            right = max(o.position[0] + o.footprint() for o in self.objects)
            obj.position = np.array([right + GAP + obj.footprint(), 0.0])
        self.objects.append(obj)
        self.selected = len(self.objects) - 1
        self._request_bake()
        self.frame_all()
        return obj

    def remove_selected(self) -> None:
        if self.selected is None:
            return
        self.objects.pop(self.selected)
        self.selected = (min(self.selected, len(self.objects) - 1) if self.objects else None)

    def next_mesh_path(self) -> Optional[Path]:
        """The mesh file after the last one loaded, in its folder (name order, wrapping)."""
        if self._load_cycle is None:
            return None
        folder = self._load_cycle.parent
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES and p.is_file())
        if not files:
            return None
        names = [p.name for p in files]
        i = names.index(self._load_cycle.name) + 1 if self._load_cycle.name in names else 0
        return files[i % len(files)]

    def load_next_mesh(self) -> bool:
        path = self.next_mesh_path()
        if path is None:
            self.error("no mesh folder to load from yet: drop a mesh file on the window")
            return False
        return self.load_mesh(path)

    def files_dropped(self, paths: Sequence[str | Path]) -> None:
        for p in paths:
            self.load_mesh(p)

    def select(self, index: Optional[int]) -> None:
        if index is not None and not 0 <= index < len(self.objects):
            raise SceneError(f"no object {index}; there are {len(self.objects)}")
        self.selected = index

    def select_next(self) -> None:
        if self.objects:
            self.selected = 0 if self.selected is None else (self.selected + 1) % len(self.objects)

    def move_object(self, index: int, dx: float, dz: float) -> None:
        """Slide object ``index`` over the ground by (dx, dz) world units; no re-bake."""
        self.objects[index].position = self.objects[index].position + np.array([dx, dz], dtype=np.float64)

    def rotate_object(self, index: int, degrees: float) -> None:
        """Turn object ``index`` about the vertical through its centre; no re-bake."""
        obj = self.objects[index]
        obj.yaw = (obj.yaw + degrees) % 360.0

    def move_selected(self, dx: float, dz: float) -> None:
        if self.selected is not None:
            self.move_object(self.selected, dx, dz)

    def rotate_selected(self, degrees: float) -> None:
        if self.selected is not None:
            self.rotate_object(self.selected, degrees)

    # -- display toggles ---------------------------------------------------------------------
    def toggle_ao(self) -> None:
        self.ao = not self.ao

    def toggle_ao_only(self) -> None:
        self.ao_only = not self.ao_only

    def toggle_bounce(self) -> None:
        """The first bounce on or off: the light each model reflects onto what its volume covers."""
        self.bounce = not self.bounce

    def toggle_shadows(self) -> None:
        """The key light's soft shadow (``lib/ao_distance.glsl``) on or off. Each object's
        distance field comes from its bake, so turning it on re-bakes with ``distance=True``;
        turning it off keeps the fields (no re-bake) and stops tracing them."""
        self.shadows = not self.shadows
        if self.shadows and not self.settings.distance:
            self._change(distance=True)

    def toggle_form_factor(self) -> None:
        """Exact (Snyder's clipped cap) or fast (within 0.0136 of it) form factor."""
        self.form_factor = "fast" if self.form_factor == "exact" else "exact"

    def toggle_box(self) -> None:
        self.show_box = not self.show_box

    def toggle_coverage(self) -> None:
        self.show_coverage = not self.show_coverage

    def toggle_help(self) -> None:
        self.show_help = not self.show_help

    def toggle_text(self) -> None:
        self.show_text = not self.show_text

    def set_slice_mode(self, mode: str) -> None:
        if mode not in SLICE_MODES:
            raise SceneError(f"slice mode must be one of {', '.join(SLICE_MODES)}, not {mode!r}")
        if mode == "octant" and not self.has_octants:
            raise SceneError("the solid-angle propagation keeps no swept octants to slice; "
                             "switch to the sweep (I) for the octant slice")
        self.slice_mode = mode
        if mode == "octant":
            self._request_octants()

    def cycle_slice(self) -> None:
        """The next slice mode, past the octant slice when the volumes have no octants."""
        modes = SLICE_MODES if self.has_octants else tuple(m for m in SLICE_MODES if m != "octant")
        at = modes.index(self.slice_mode) if self.slice_mode in modes else 0
        self.set_slice_mode(modes[(at + 1) % len(modes)])

    @property
    def has_octants(self) -> bool:
        """Whether bakes with the current settings can keep their swept octants (the sweep's)."""
        return self.settings.propagation == "sweep"

    def cycle_slice_axis(self) -> None:
        self.slice_axis = SLICE_AXES[(SLICE_AXES.index(self.slice_axis) + 1) % len(SLICE_AXES)]

    def next_octant(self) -> None:
        self.slice_octant = (self.slice_octant + 1) % 8

    def move_slice(self, delta: float) -> None:
        """Move the slice by ``delta`` box fractions (it stops moving by itself)."""
        self.slice_moving = False
        self.slice_position = _clamp(self.slice_position + delta, 0.0, 1.0)

    def toggle_slice_motion(self) -> None:
        self.slice_moving = not self.slice_moving

    def tick(self, seconds: float) -> None:
        """Advance time-driven things (the moving slice) by ``seconds``."""
        if self.slice_mode != "off" and self.slice_moving:
            p = self.slice_position + self._slice_direction * SLICE_SPEED * seconds
            if p > 1.0 or p < 0.0:
                self._slice_direction = -self._slice_direction
                p = _clamp(p, 0.0, 1.0)
            self.slice_position = p

    # -- bake settings -----------------------------------------------------------------------
    def set_resolution(self, n: int) -> None:
        if n not in RESOLUTIONS:
            raise SceneError(f"resolution must be one of {', '.join(map(str, RESOLUTIONS))}, not {n}")
        self._change(resolution=n)

    def set_combine(self, name: str) -> None:
        if name not in COMBINE_MODES:
            raise SceneError(f"combine must be one of {', '.join(COMBINE_MODES)}, not {name!r}")
        self._change(combine=name)

    def cycle_combine(self) -> None:
        self.set_combine(COMBINE_MODES[(COMBINE_MODES.index(self.settings.combine) + 1) % len(COMBINE_MODES)])

    def set_propagation(self, propagation: str, composition: str = "bands") -> None:
        """``BakeOptions.propagation`` and ``composition`` (one of :data:`SPREADS`); leaving
        the sweep leaves the octant slice, which only the sweep's volumes have, for the W slice."""
        if (propagation, composition) not in SPREADS:
            raise SceneError(f"propagation and composition must be one of "
                             f"{', '.join(f'{p}/{c}' for p, c in SPREADS)}, not {propagation}/{composition}")
        if propagation != "sweep" and self.slice_mode == "octant":
            self.slice_mode = "W"
        self._change(propagation=propagation, composition=composition)

    def cycle_propagation(self) -> None:
        """The next of :data:`SPREADS`: sweep, solid angle, solid angle composed by visibility."""
        now = (self.settings.propagation, self.settings.composition)
        self.set_propagation(*SPREADS[(SPREADS.index(now) + 1) % len(SPREADS)])

    def toggle_two_sided(self) -> None:
        self._change(two_sided=not self.settings.two_sided)

    def cycle_voxelize_method(self) -> None:
        options = (None,) + VOXELIZE_METHODS
        self._change(voxelize_method=options[(options.index(self.settings.voxelize_method) + 1) % len(options)])

    def cycle_sweep_method(self) -> None:
        options = (None,) + SWEEP_METHODS
        self._change(sweep_method=options[(options.index(self.settings.sweep_method) + 1) % len(options)])

    def rebake(self) -> None:
        """Bake every object again with the current settings."""
        for obj in self.objects:
            obj.baked = None
        self._request_bake()

    def _change(self, **kwargs) -> None:
        self.settings = replace(self.settings, **kwargs)
        self._request_bake()

    def _request_bake(self) -> None:
        if self.bake_requested_at is None:
            self.bake_requested_at = self.clock()

    def _request_octants(self) -> None:
        if any(o.volume is not None and o.volume.octants is None for o in self.objects):
            self._request_bake()

    def pending(self) -> list[int]:
        """Objects whose volume does not match the settings (or lacks what the view needs)."""
        out = []
        for i, obj in enumerate(self.objects):
            need_octants = self.slice_mode == "octant" and self.has_octants
            if obj.failed == self.settings:
                continue
            if (obj.volume is None or obj.baked != self.settings
                    or (need_octants and obj.volume.octants is None)
                    or (self.show_coverage and obj.coverage is None and self.coverage_fn is not None)):
                out.append(i)
        return out

    @property
    def needs_bake(self) -> bool:
        return bool(self.pending())

    def process(self) -> list[int]:
        """Run the pending bakes (and coverage voxelisations) now; returns the objects whose
        volume changed. A failed bake keeps the old volume and shows the error."""
        changed = []
        if self.baker is None:
            return changed
        for i in self.pending():
            obj = self.objects[i]
            try:
                keep = self.slice_mode == "octant" and self.has_octants
                if obj.volume is None or obj.baked != self.settings or (keep and obj.volume.octants is None):
                    volume = self.baker(obj.mesh, self.settings, keep)
                    obj.volume, obj.baked, obj.coverage = volume, self.settings, None
                    self.last_bake = {"name": obj.name, "settings": self.settings.describe(),
                                      "timings": dict(volume.timings)}
                    changed.append(i)
                if self.show_coverage and obj.coverage is None and self.coverage_fn is not None:
                    obj.coverage = self.coverage_fn(obj.mesh, obj.volume.grid, obj.baked)
                    changed.append(i)
            except AogpuError as exc:
                # Keep whatever volume there was; stop asking until the settings change again.
                self.error(f"bake of {obj.name} failed: {' '.join(str(exc).split())}")
                obj.failed = self.settings
                if obj.volume is None:
                    self.objects.pop(i)
                    self.selected = (len(self.objects) - 1) if self.objects else None
                break
        return changed

    def presented(self) -> Optional[float]:
        """Call after a frame is on screen: the seconds since the change it shows was asked
        for (once per change), or None. Only counts once nothing is pending."""
        if self.bake_requested_at is None or self.needs_bake:
            return None
        seconds = self.clock() - self.bake_requested_at
        self.bake_requested_at = None
        self.latencies.append((self.settings.describe(), seconds))
        return seconds

    # -- camera ----------------------------------------------------------------------------
    def orbit(self, d_azimuth: float, d_elevation: float) -> None:
        v = self.view
        v.azimuth = (v.azimuth + d_azimuth) % 360.0
        v.elevation = _clamp(v.elevation + d_elevation, -5.0, 89.0)

    def zoom(self, factor: float) -> None:
        """Multiply the camera distance by ``factor`` (> 0), kept within [0.05, 40]."""
        if not factor > 0.0:
            raise SceneError(f"zoom factor must be > 0, got {factor}")
        self.view.distance = _clamp(self.view.distance * factor, 0.05, 40.0)

    def pan(self, dx: float, dy: float) -> None:
        """Move the target by (dx, dy) view heights, right and up on screen."""
        cam = self.view.camera()
        view = cam.view()
        right, up = view[0, :3], view[1, :3]
        height = 2.0 * np.linalg.norm(cam.eye - cam.target) * math.tan(math.radians(self.view.fov_y) / 2)
        self.view.target = self.view.target - (right * dx + up * dy) * height

    def frame_all(self) -> None:
        """Aim the camera at all objects."""
        if not self.objects:
            return
        boxes = np.concatenate([transform_points(o.model, o.mesh.bounds[[0, 1]]) for o in self.objects])
        corners = np.array([[x, y, z] for x in (boxes[:, 0].min(), boxes[:, 0].max())
                            for y in (boxes[:, 1].min(), boxes[:, 1].max())
                            for z in (boxes[:, 2].min(), boxes[:, 2].max())])
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        self.view.target = (lo + hi) / 2
        self.view.radius = max(float(np.linalg.norm(hi - lo) / 2), 1e-3)

    def reset_camera(self) -> None:
        target, radius = self.view.target, self.view.radius
        self.view = OrbitView()
        self.frame_all()
        if not self.objects:
            self.view.target, self.view.radius = target, radius

    # -- picking and dragging ------------------------------------------------------------------
    def ray(self, x: float, y: float, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """World ray (origin, unit direction) through the point (x, y) in normalised device
        coordinates ([-1, 1], y up) of a view of ``aspect`` width/height."""
        cam = self.view.camera()
        inv = np.linalg.inv(cam.projection(aspect) @ cam.view())
        near = inv @ np.array([x, y, -1.0, 1.0])
        far = inv @ np.array([x, y, 1.0, 1.0])
        a, b = near[:3] / near[3], far[:3] / far[3]
        return a, (b - a) / np.linalg.norm(b - a)

    def pick(self, x: float, y: float, aspect: float) -> Optional[int]:
        """The object whose (turned) box the ray through (x, y) meets first, or None."""
        origin, direction = self.ray(x, y, aspect)
        best, best_t = None, math.inf
        for i, obj in enumerate(self.objects):
            inv = np.linalg.inv(obj.model)
            o = inv[:3, :3] @ origin + inv[:3, 3]
            d = inv[:3, :3] @ direction
            lo, hi = obj.mesh.bounds
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (lo - o) / d, (hi - o) / d
            t1 = np.where(np.isnan(t1), -math.inf, t1)
            t2 = np.where(np.isnan(t2), math.inf, t2)
            t_near, t_far = np.minimum(t1, t2).max(), np.maximum(t1, t2).min()
            if t_near <= t_far and t_far > 0 and t_near < best_t:
                best, best_t = i, max(t_near, 0.0)
        return best

    def ground_point(self, x: float, y: float, aspect: float) -> Optional[np.ndarray]:
        """(x, z) where the ray through (x, y) meets the ground, or None above the horizon."""
        origin, direction = self.ray(x, y, aspect)
        if direction[1] >= -1e-6:
            return None
        t = -origin[1] / direction[1]
        p = origin + t * direction
        return np.array([p[0], p[2]])

    def begin_drag(self, x: float, y: float, aspect: float) -> bool:
        """Start dragging the object under (x, y) over the ground; selects it. Returns False
        (nothing picked) so the caller can orbit instead."""
        hit = self.pick(x, y, aspect)
        if hit is None:
            self._drag = None
            return False
        self.selected = hit
        start = self.ground_point(x, y, aspect)
        self._drag = {"index": hit, "last": start}
        return True

    def drag_to(self, x: float, y: float, aspect: float) -> None:
        if self._drag is None:
            return
        p = self.ground_point(x, y, aspect)
        if p is None or self._drag["last"] is None:
            self._drag["last"] = p
            return
        d = p - self._drag["last"]
        self.move_object(self._drag["index"], float(d[0]), float(d[1]))
        self._drag["last"] = p

    def end_drag(self) -> None:
        self._drag = None

    @property
    def dragging(self) -> bool:
        return self._drag is not None

    # -- output -----------------------------------------------------------------------------
    def request_screenshot(self) -> None:
        self.screenshot_requested = True

    def request_quit(self) -> None:
        self.quit_requested = True

    def error(self, text: str) -> None:
        self.messages.append((self.clock(), text, True))

    def note(self, text: str) -> None:
        self.messages.append((self.clock(), text, False))

    def current_messages(self) -> list[tuple[str, bool]]:
        now = self.clock()
        self.messages = [m for m in self.messages if now - m[0] < MESSAGE_SECONDS][-4:]
        return [(text, is_error) for _, text, is_error in self.messages]

    # -- what is drawn ------------------------------------------------------------------------
    def scene(self) -> Scene:
        """The :class:`~aogpu.render.scene.Scene` the offscreen renderer would draw for this
        state: every object with its volume (meshes hidden in the coverage view)."""
        objs = [SceneObject(o.mesh, o.volume, o.model, albedo=drawn_albedo(o.volume, SceneObject.albedo),
                            visible=not self.show_coverage) for o in self.objects]
        centre = self.view.target
        ground = Ground(height=0.0, half_size=max(40.0, 40.0 * self.view.radius), center=(centre[0], centre[2]))
        return Scene(objs, self.view.camera(), ground=ground)

    def render_output(self) -> str:
        return "ao" if self.ao_only else "shaded"

    def status_lines(self, frame_seconds: Optional[float] = None) -> list[str]:
        """The always-on text: frame time, settings, the last bake's stage times."""
        lines = []
        if frame_seconds is not None:
            lines.append(f"frame {frame_seconds * 1e3:.1f} ms ({1.0 / max(frame_seconds, 1e-9):.0f} fps)"
                         f"  AO {'on' if self.ao else 'off'}{'  [AO term]' if self.ao_only else ''}"
                         f"{'  bounce' if self.bounce and self.ao else ''}"
                         f"{'  shadows' if self.shadows else ''}"
                         f"  form factor {self.form_factor}")
        lines.append(f"bake: {self.settings.describe()}")
        if self.last_bake is not None:
            t = self.last_bake["timings"]
            stages = [k for k in ("upload", "voxelize", "sweep", "encode", "readback") if k in t]
            total = t.get("total", sum(t[k] for k in stages))
            lines.append(f"last bake {self.last_bake['name']}: " + " ".join(f"{k} {t[k] * 1e3:.1f}" for k in stages)
                         + f" = {total * 1e3:.1f} ms")
        if self.latencies:
            what, seconds = self.latencies[-1]
            lines.append(f"bake to screen {seconds * 1e3:.0f} ms ({what.split()[0]})")
        if self.needs_bake:
            lines.append("baking ...")
        if self.selected is not None and self.selected < len(self.objects):
            o = self.objects[self.selected]
            lines.append(f"selected {self.selected + 1}/{len(self.objects)}: {o.name} "
                         f"({len(o.mesh.faces)} faces, up {o.up}) at x {o.position[0]:.2f} z {o.position[1]:.2f} "
                         f"turn {o.yaw:.0f}")
        if self.slice_mode != "off":
            what = f"octant {self.slice_octant}" if self.slice_mode == "octant" else self.slice_mode
            lines.append(f"slice {what} across {self.slice_axis} at {self.slice_position:.2f}")
        return lines


#: Keys and what they do, for the on-screen help and the README (the window maps them).
KEY_HELP = (
    ("drag (left)", "orbit; on an object: move it over the ground"),
    ("drag (right/middle), scroll", "pan, zoom"),
    ("Tab / arrows / Q E", "select next / move selected / turn selected"),
    ("A / T / K", "AO on-off / AO term only / form factor exact-fast"),
    ("N", "first bounce on-off (light the models reflect onto what they occlude)"),
    ("U", "key-light soft shadow through the distance fields on-off (re-bakes with them)"),
    ("B / V", "volume box / voxelised coverage"),
    ("S / X / O", "slice: off-W-direction-octant / axis / next octant"),
    (", . / M", "move slice / slice moves by itself"),
    ("1 2 3 4", "resolution 16 32 64 128 (re-bakes)"),
    ("C / D", "next combine function / two-sided"),
    ("I", "propagation: sweep / solid angle / by visibility / + own cell (re-bakes; contact shadows)"),
    ("G / W / Enter", "voxelise method / sweep method / bake again"),
    ("L / Delete / drop a file", "load next mesh in folder / remove selected / load it"),
    ("P / F / R", "screenshot / frame all / reset camera"),
    ("H / Esc", "this help / quit"),
)
