"""The offscreen forward renderer: draws a :class:`Scene` into a float framebuffer on the
headless context (no multisampling) and returns numpy images.

Shaders: ``shaders/render/scene.vert`` and ``scene.frag``; the AO code in the fragment shader
is the library's ``aoVolumeOcclusion``, one call per volume, visibilities multiplied.
"""

from __future__ import annotations

import hashlib
import time
import weakref
from typing import Optional

import moderngl
import numpy as np

from ..errors import SceneError
from ..evaluate import FORM_FACTORS
from ..gl.context import Context, default_context
from ..gpu_evaluate import volume_texture
from ..mesh import Mesh
from ..volume import AOVolume
from .geometry import corner_normals
from .scene import Scene
from .transforms import gl_bytes, similarity_scale

#: Output modes of ``shaders/render/scene.frag`` (``RENDER_OUTPUT``), by name.
OUTPUTS = ("shaded", "ao", "data", "bounce")

#: Most volumes one draw evaluates (texture units stay well under GL's minimum of 16).
MAX_VOLUMES = 8

#: Largest image side; GL guarantees 4096 framebuffers on every 4.3 device we target.
MAX_SIZE = 8192


class Renderer:
    """Draws scenes at ``size`` = (width, height) pixels. Keeps its GL buffers and textures
    per mesh and per volume, so re-rendering a moved object re-uploads nothing.

    ``reuse_by_identity=True`` finds a volume's texture by the identity of its ``data`` array
    instead of hashing the contents every draw (32 MB per 128^3 volume): for callers such as
    the viewer that never edit a volume's data in place (a re-bake is a new array).
    """

    def __init__(self, size: tuple[int, int], context: Optional[Context] = None,
                 reuse_by_identity: bool = False) -> None:
        width, height = (int(v) for v in size)
        if not (1 <= width <= MAX_SIZE and 1 <= height <= MAX_SIZE):
            raise SceneError(f"image size must be within 1..{MAX_SIZE} per side, got {width}x{height}")
        self.ctx = context or default_context()
        self.size = (width, height)
        # Every method that touches GL makes the context current first: objects made while
        # another context is current (a CLI call's, a window's) are made in that one, and a
        # later release deletes whatever holds the same name there (tests/test_context.py).
        self.ctx.make_current()
        gl = self.ctx.gl
        self._color = gl.texture(self.size, 4, dtype="f4")
        self._depth = gl.depth_renderbuffer(self.size)
        # moderngl binds the last-bound framebuffer again after making one; if its owner
        # released it while bound, that is GL_INVALID_OPERATION on a shared context.
        self.ctx.unbind_framebuffer()
        self.fbo = gl.framebuffer(color_attachments=[self._color], depth_attachment=self._depth)
        self._meshes: dict[str, tuple] = {}
        self._textures: dict[str, moderngl.Texture3D] = {}
        self._ground = None
        self._reuse_by_identity = reuse_by_identity
        self._keys_by_id: dict[int, tuple] = {}   # id(data) -> (weakref(data), texture key)

    # -- resources -------------------------------------------------------------------------
    def _mesh_buffer(self, mesh: Mesh) -> moderngl.Buffer:
        key = mesh.digest
        if key not in self._meshes:
            normals = corner_normals(mesh.vertices, mesh.faces)
            interleaved = np.concatenate([mesh.triangles, normals], axis=2).reshape(-1, 6)
            self._meshes[key] = (self.ctx.gl.buffer(interleaved.astype("f4").tobytes()), len(interleaved))
        return self._meshes[key]

    def _ground_buffer(self) -> moderngl.Buffer:
        if self._ground is None:
            # Unit square in x/z at y = 0, normal +y; scaled and placed by its model matrix.
            quad = np.array([[-1, 0, -1, 0, 1, 0], [-1, 0, 1, 0, 1, 0], [1, 0, 1, 0, 1, 0],
                             [-1, 0, -1, 0, 1, 0], [1, 0, 1, 0, 1, 0], [1, 0, -1, 0, 1, 0]], "f4")
            self._ground = (self.ctx.gl.buffer(quad.tobytes()), 6)
        return self._ground

    def _texture_key(self, volume: AOVolume) -> str:
        if self._reuse_by_identity:
            known = self._keys_by_id.get(id(volume.data))
            if known is not None and known[0]() is volume.data:
                return known[1]
        data = np.ascontiguousarray(volume.data, dtype=np.float32)
        key = hashlib.sha1(data.tobytes()).hexdigest() + str(data.shape)
        if self._reuse_by_identity:
            self._keys_by_id[id(volume.data)] = (weakref.ref(volume.data), key)
        return key

    def _texture(self, volume: AOVolume) -> moderngl.Texture3D:
        key = self._texture_key(volume)
        if key not in self._textures:
            self._textures[key] = volume_texture(self.ctx, np.ascontiguousarray(volume.data, dtype=np.float32))
        return self._textures[key]

    def texture(self, volume: AOVolume) -> moderngl.Texture3D:
        """The RGBA32F 3D texture ``draw`` samples for ``volume`` (uploaded once, then kept)."""
        self.ctx.make_current()
        return self._texture(volume)

    def release_volume(self, volume: AOVolume) -> None:
        """Free ``volume``'s texture now (a viewer re-baking often would otherwise keep every
        texture it ever drew); drawing the volume again uploads it again."""
        key = self._texture_key(volume)
        self.ctx.make_current()
        tex = self._textures.pop(key, None)
        if tex is not None:
            tex.release()
        self._keys_by_id.pop(id(volume.data), None)

    def _distance_texture(self, volume: AOVolume) -> moderngl.Texture3D:
        key = "distance:" + self._texture_key(volume)
        if key not in self._textures:
            field = np.ascontiguousarray(volume.distance, dtype=np.float32)
            nz, ny, nx = field.shape
            tex = self.ctx.gl.texture3d((nx, ny, nz), 1, field.tobytes(), dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = tex.repeat_z = False
            self._textures[key] = tex
        return self._textures[key]

    def program(self, n_volumes: int, output: str = "shaded", form_factor: str = "exact",
                bounce: bool = False, n_distance: int = 0) -> moderngl.Program:
        """The compiled scene program for ``n_volumes`` volumes (0 = the plain pass);
        ``bounce`` adds each volume's first bounce (``lib/ao_bounce.glsl``) to the ambient light;
        ``n_distance`` distance fields shadow the key light."""
        if output not in OUTPUTS:
            raise SceneError(f"output must be one of {', '.join(OUTPUTS)}, not {output!r}")
        if form_factor not in FORM_FACTORS:
            raise SceneError(f"form factor must be one of {', '.join(FORM_FACTORS)}, not {form_factor!r}")
        defines = {"AO_VOLUMES": n_volumes, "RENDER_OUTPUT": OUTPUTS.index(output),
                   "AO_FORM_FACTOR": FORM_FACTORS.index(form_factor), "DISTANCE_SHADOWS": n_distance}
        if bounce:
            defines["AO_BOUNCE"] = 1
        return self.ctx.program("render/scene.vert", "render/scene.frag", defines=defines)

    # -- drawing -----------------------------------------------------------------------------
    def draw(self, scene: Scene, ao: bool = True, output: str = "shaded", form_factor: str = "exact",
             ao_strength: float = 1.0, target: Optional[moderngl.Framebuffer] = None,
             viewport: Optional[tuple[int, int, int, int]] = None, bounce: bool = False,
             shadows: bool = False) -> None:
        """Draw ``scene`` into the framebuffer (no readback). ``ao=False`` uses the plain pass:
        the same shading with no AO code compiled in. ``bounce=True`` adds the light each
        object with a volume reflects onto what its volume covers (its own ``albedo``, the key
        light and the ambient sky; world +y up), to the ambient term. ``shadows`` gives the key
        light a soft shadow sphere-traced through the distance field of every object baked with
        one (``distance=True``; objects without one cast none). ``target`` draws into another
        framebuffer instead (a window's), within ``viewport`` = (x, y, width, height) pixels
        (default: all of ``target``); only that rectangle is cleared."""
        volumes = scene.volumes if ao else []
        if len(volumes) > MAX_VOLUMES:
            raise SceneError(f"at most {MAX_VOLUMES} AO volumes per scene, got {len(volumes)}")
        if output == "bounce" and not bounce:
            raise SceneError("output='bounce' needs bounce=True")
        fields = [o for o in scene.objects if o.volume is not None and o.volume.distance is not None] \
            if shadows else []
        if len(volumes) + len(fields) > 2 * MAX_VOLUMES:
            raise SceneError(f"at most {MAX_VOLUMES} distance fields per scene, got {len(fields)}")
        self.ctx.make_current()
        prog = self.program(len(volumes), output, form_factor, bounce=bounce and bool(volumes),
                            n_distance=len(fields))
        gl = self.ctx.gl
        fbo = self.fbo if target is None else target
        if viewport is None:
            viewport = (0, 0) + tuple(fbo.size) if target is not None else (0, 0) + self.size
        fbo.use()
        fbo.viewport = viewport
        bg = scene.background
        fbo.clear(*(bg if output == "shaded" else (1.0, 1.0, 1.0) if output == "ao" else (0.0,) * 3),
                  0.0 if output == "data" else 1.0, depth=1.0, viewport=viewport)
        gl.enable(moderngl.DEPTH_TEST)
        gl.disable(moderngl.CULL_FACE)  # open meshes and one-sided leaves show both sides

        width, height = viewport[2], viewport[3]
        view_proj = scene.camera.projection(width / height) @ scene.camera.view()
        self._set(prog, "u_viewProjection", gl_bytes(view_proj))
        self._set(prog, "u_ambient", tuple(float(v) for v in scene.lights.ambient))
        self._set(prog, "u_keyColor", tuple(float(v) for v in scene.lights.key_color))
        self._set(prog, "u_keyDirection", tuple(float(v) for v in scene.lights.direction()))
        self._set(prog, "u_aoStrength", float(ao_strength))
        if volumes:
            for unit, obj in enumerate(volumes):
                self._texture(obj.volume).use(unit)
            self._set(prog, "u_volume", np.arange(len(volumes), dtype="i4").tobytes())
            self._set(prog, "u_worldToVolume", b"".join(gl_bytes(o.world_to_volume()) for o in volumes))
            if bounce:
                self._set(prog, "u_volumeAlbedo", np.array([o.albedo for o in volumes], "f4").tobytes())
                self._set(prog, "u_up", (0.0, 1.0, 0.0))
        if fields:
            units = np.arange(len(volumes), len(volumes) + len(fields), dtype="i4")
            for unit, obj in zip(units, fields):
                self._distance_texture(obj.volume).use(int(unit))
            self._set(prog, "u_distance", units.tobytes())
            self._set(prog, "u_distanceToVolume", b"".join(gl_bytes(o.world_to_volume()) for o in fields))
            scales = [similarity_scale(o.model) for o in fields]
            self._set(prog, "u_distanceScale", np.array(scales, "f4").tobytes())
            # Start a cell and a half off the surface: the field is exact only at cell centres.
            cell = max(float(np.min(o.volume.grid.cell_size)) * s for o, s in zip(fields, scales))
            self._set(prog, "u_shadowStart", 1.5 * cell)
            self._set(prog, "u_shadowSoftness", 8.0)

        draws = []
        if scene.ground is not None:
            g = scene.ground
            model = np.eye(4)
            model[0, 0] = model[2, 2] = g.half_size
            model[:3, 3] = (g.center[0], g.height, g.center[1])
            draws.append((self._ground_buffer(), model, np.eye(3), g.albedo))
        for obj in scene.objects:
            if obj.visible:
                scale = similarity_scale(obj.model)
                draws.append((self._mesh_buffer(obj.mesh), obj.model, obj.model[:3, :3] / scale, obj.albedo))
        for (buffer, count), model, normal_matrix, albedo in draws:
            self._set(prog, "u_model", gl_bytes(model))
            self._set(prog, "u_normalMatrix", gl_bytes(normal_matrix))
            self._set(prog, "u_albedo", tuple(float(v) for v in albedo))
            vao = gl.vertex_array(prog, [(buffer, "3f 3f", "in_position", "in_normal")])
            try:
                vao.render(moderngl.TRIANGLES, vertices=count)
            finally:
                vao.release()

    @staticmethod
    def _set(prog: moderngl.Program, name: str, value) -> None:
        # The plain pass compiles some uniforms away; setting them there is a no-op.
        member = prog.get(name, None)
        if member is None:
            return
        if isinstance(value, bytes):
            member.write(value)
        else:
            member.value = value

    def read(self) -> np.ndarray:
        """The framebuffer as (H, W, 4) float32, row 0 at the top."""
        width, height = self.size
        self.ctx.make_current()
        raw = self.fbo.read(components=4, dtype="f4")
        return np.frombuffer(raw, dtype=np.float32).reshape(height, width, 4)[::-1].copy()

    def render(self, scene: Scene, ao: bool = True, output: str = "shaded", form_factor: str = "exact",
               ao_strength: float = 1.0, bounce: bool = False, shadows: bool = False) -> np.ndarray:
        """Draw and read back: (H, W, 4) float32 (``shaded``/``ao``: display values in [0, 1];
        ``data``: occlusion and world x, y, z per pixel, 0 where nothing was drawn; ``bounce``
        (with ``bounce=True``): the first bounce's linear irradiance)."""
        self.draw(scene, ao=ao, output=output, form_factor=form_factor, ao_strength=ao_strength, bounce=bounce,
                  shadows=shadows)
        return self.read()

    def time_draw(self, scene: Scene, runs: int = 9, **kwargs) -> list[float]:
        """Seconds per ``draw`` (finished on the GPU), one warm-up draw first; for benchmarks."""
        self.draw(scene, **kwargs)
        self.ctx.gl.finish()
        out = []
        for _ in range(runs):
            start = time.perf_counter()
            self.draw(scene, **kwargs)
            self.ctx.gl.finish()
            out.append(time.perf_counter() - start)
        return out

    def release(self) -> None:
        if self.ctx.released:  # its objects went with it
            return
        self.ctx.make_current()
        for buffer, _ in self._meshes.values():
            buffer.release()
        for tex in self._textures.values():
            tex.release()
        if self._ground is not None:
            self._ground[0].release()
        self.ctx.unbind_framebuffer()  # a bound framebuffer, released, breaks the next one made
        self.fbo.release()
        self._color.release()
        self._depth.release()
        self._meshes.clear()
        self._textures.clear()
        self._ground = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def to_uint8(image: np.ndarray) -> np.ndarray:
    """(H, W, >=3) display values in [0, 1] to (H, W, 3) uint8 (round to nearest)."""
    return np.rint(np.clip(image[..., :3], 0.0, 1.0) * 255.0).astype(np.uint8)
