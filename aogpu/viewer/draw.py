"""Draws a :class:`~aogpu.viewer.state.ViewerState` into a framebuffer: the scene through the
offscreen renderer (:class:`aogpu.render.renderer.Renderer`, the same ``shaders/render/scene.*``),
then the viewer's overlays from ``shaders/viewer/``: volume boxes, the slice, the coverage
cubes and the text panel.
"""

from __future__ import annotations

import weakref
from typing import Optional, Sequence

import moderngl
import numpy as np

from ..gl.context import Context
from ..render.renderer import Renderer
from ..render.scene import Scene
from ..render.transforms import gl_bytes, similarity_scale
from ..volume import AOVolume
from .state import SLICE_MODES, ViewerObject, ViewerState

#: Box edge colours (display values): the selected object's and the others'.
SELECTED_COLOR = (1.0, 0.78, 0.1)
BOX_COLOR = (0.25, 0.3, 0.4)

# The 12 edges of the unit cube as pairs of corner indices (corner bit 0 = x, 1 = y, 2 = z).
_EDGES = [(a, a | bit) for bit in (1, 2, 4) for a in range(8) if not a & bit]


def _unit_cube() -> np.ndarray:
    """(36, 6) float32: the cube [-0.5, 0.5]^3 as triangles with face normals."""
    out = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [(axis + 1) % 3, (axis + 2) % 3]
            n = np.zeros(3)
            n[axis] = sign
            quad = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = 0.5 * sign
                p[u], p[v] = 0.5 * a, 0.5 * b
                quad.append(np.concatenate([p, n]))
            out.extend(quad)
    return np.asarray(out, dtype=np.float32)


def slice_mesh_axis(obj: ViewerObject, world_axis: str) -> tuple[int, bool]:
    """The mesh axis that the object's standing placement turns onto ``world_axis`` (before
    its own turn about y), and whether it points the other way."""
    row = obj.base[ "xyz".index(world_axis), :3]
    axis = int(np.argmax(np.abs(row)))
    return axis, bool(row[axis] < 0)


class ViewerRenderer:
    """Draws viewer frames on ``context`` (the window's, wrapped by :meth:`Context.wrap`)."""

    def __init__(self, context: Context) -> None:
        self.ctx = context
        # The renderer's own framebuffer is never drawn into here (frames go to the window's),
        # so keep it tiny.
        self.renderer = Renderer((16, 16), context, reuse_by_identity=True)
        context.make_current()
        gl = context.gl
        self._cube = gl.buffer(_unit_cube().tobytes())
        self._quad = gl.buffer(np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], "f4").tobytes())
        self._octants: dict[int, tuple] = {}    # id(volume) -> (weakref, octant, texture)
        self._voxels: dict[int, tuple] = {}     # id(coverage) -> (weakref, buffer, count)
        self._text: Optional[tuple] = None      # (image bytes digest, texture, (w, h))
        self._drawn: dict[int, AOVolume] = {}   # volumes drawn last frame, by id

    # -- programs -----------------------------------------------------------------------
    def _program(self, name: str, defines: Optional[dict] = None) -> moderngl.Program:
        return self.ctx.program(f"viewer/{name}.vert", f"viewer/{name}.frag", defines=defines)

    # -- frame ----------------------------------------------------------------------------
    def draw(self, state: ViewerState, target: moderngl.Framebuffer,
             viewport: Optional[tuple[int, int, int, int]] = None,
             text: Optional[np.ndarray] = None) -> Scene:
        """Draw one frame of ``state`` into ``target`` (within ``viewport``, default all of
        it); ``text`` is a premultiplied RGBA panel (H, W, 4) for the top left. Returns the
        scene that was drawn."""
        self.ctx.make_current()
        if viewport is None:
            viewport = (0, 0) + tuple(target.size)
        scene = state.scene()
        self.renderer.draw(scene, ao=state.ao, output=state.render_output(), form_factor=state.form_factor,
                           target=target, viewport=viewport, bounce=state.bounce,
                           shadows=state.shadows)
        gl = self.ctx.gl
        view_proj = scene.camera.projection(viewport[2] / viewport[3]) @ scene.camera.view()
        if state.show_coverage:
            self._draw_coverage(state, view_proj)
        if state.slice_mode != "off":
            self._draw_slices(state, view_proj)
        if state.show_box:
            self._draw_boxes(state, view_proj)
        if text is not None and text.size:
            self._draw_text(text, viewport)
        gl.disable(moderngl.BLEND)
        self._forget_stale(state)
        return scene

    def _forget_stale(self, state: ViewerState) -> None:
        # Re-baking makes new volumes every time; free what no object holds any more.
        live = {id(o.volume): o.volume for o in state.objects if o.volume is not None}
        for key, vol in list(self._drawn.items()):
            if key not in live:
                self.renderer.release_volume(vol)
        self._drawn = live
        for cache in (self._octants, self._voxels):
            for key, entry in list(cache.items()):
                if entry[0]() is None or (cache is self._octants and key not in live):
                    entry[-1 if cache is self._octants else 1].release()
                    del cache[key]

    # -- overlays ----------------------------------------------------------------------------
    def _draw_boxes(self, state: ViewerState, view_proj: np.ndarray) -> None:
        verts = []
        for i, obj in enumerate(state.objects):
            if obj.volume is None:
                continue
            lo, hi = obj.volume.bounds
            corners = np.array([[(hi if c & 1 else lo)[0], (hi if c & 2 else lo)[1], (hi if c & 4 else lo)[2]]
                                for c in range(8)])
            world = corners @ obj.model[:3, :3].T + obj.model[:3, 3]
            colour = SELECTED_COLOR if i == state.selected else BOX_COLOR
            for a, b in _EDGES:
                verts += [list(world[a]) + list(colour), list(world[b]) + list(colour)]
        if not verts:
            return
        gl = self.ctx.gl
        prog = self._program("lines")
        prog["u_viewProjection"].write(gl_bytes(view_proj))
        buf = gl.buffer(np.asarray(verts, "f4").tobytes())
        vao = gl.vertex_array(prog, [(buf, "3f 3f", "in_position", "in_color")])
        try:
            gl.enable(moderngl.DEPTH_TEST)
            vao.render(moderngl.LINES, vertices=len(verts))
        finally:
            vao.release()
            buf.release()

    def _octant_texture(self, volume: AOVolume, octant: int) -> moderngl.Texture3D:
        entry = self._octants.get(id(volume))
        if entry is not None and entry[0]() is volume and entry[1] == octant:
            return entry[2]
        if entry is not None:
            entry[2].release()
        nx, ny, nz = volume.resolution
        data = np.ascontiguousarray(volume.octants[octant], dtype=np.float32)
        tex = self.ctx.gl.texture3d((nx, ny, nz), 1, data.tobytes(), dtype="f4")
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = False
        self._octants[id(volume)] = (weakref.ref(volume), octant, tex)
        return tex

    def _draw_slices(self, state: ViewerState, view_proj: np.ndarray) -> None:
        gl = self.ctx.gl
        mode = SLICE_MODES.index(state.slice_mode) - 1          # 0 W, 1 direction, 2 octant
        prog = self._program("slice", {"SLICE_MODE": mode})
        prog["u_viewProjection"].write(gl_bytes(view_proj))
        gl.enable(moderngl.DEPTH_TEST)
        for obj in state.objects:
            vol = obj.volume
            if vol is None or (mode == 2 and vol.octants is None):
                continue
            axis, flipped = slice_mesh_axis(obj, state.slice_axis)
            t = 1.0 - state.slice_position if flipped else state.slice_position
            u, v = (axis + 1) % 3, (axis + 2) % 3
            corners = []
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 0), (1, 1), (0, 1)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = t, a, b
                corners.append(p)
            prog["u_lo"].value = tuple(float(x) for x in vol.bounds[0])
            prog["u_hi"].value = tuple(float(x) for x in vol.bounds[1])
            prog["u_model"].write(gl_bytes(obj.model))
            if mode == 2:
                self._octant_texture(vol, state.slice_octant).use(1)
                prog["u_octant"].value = 1
            else:
                self.renderer.texture(vol).use(0)
                prog["u_volume"].value = 0
            buf = gl.buffer(np.asarray(corners, "f4").tobytes())
            vao = gl.vertex_array(prog, [(buf, "3f", "in_uvw")])
            try:
                vao.render(moderngl.TRIANGLES, vertices=6)
            finally:
                vao.release()
                buf.release()

    def _voxel_buffer(self, obj: ViewerObject) -> tuple[moderngl.Buffer, int]:
        covered, seed = obj.coverage
        entry = self._voxels.get(id(obj.coverage))
        if entry is not None and entry[0]() is obj.coverage:
            return entry[1], entry[2]
        centres = obj.volume.grid.cell_centers()[covered]
        inst = np.concatenate([centres, seed[covered][:, None]], axis=1).astype("f4")
        buf = self.ctx.gl.buffer(inst.tobytes() if len(inst) else b"\0" * 16)
        # ``obj.coverage`` is a tuple; tuples cannot be weakly referenced, so hold its arrays'.
        self._voxels[id(obj.coverage)] = (weakref.ref(covered), buf, len(inst))
        return buf, len(inst)

    def _draw_coverage(self, state: ViewerState, view_proj: np.ndarray) -> None:
        gl = self.ctx.gl
        prog = self._program("voxels")
        prog["u_viewProjection"].write(gl_bytes(view_proj))
        prog["u_lightDirection"].value = tuple(float(x) for x in np.array([0.45, 0.8, 0.4]) / np.linalg.norm([0.45, 0.8, 0.4]))
        gl.enable(moderngl.DEPTH_TEST)
        for obj in state.objects:
            if obj.coverage is None or obj.volume is None:
                continue
            buf, count = self._voxel_buffer(obj)
            if count == 0:
                continue
            scale = similarity_scale(obj.model)
            prog["u_model"].write(gl_bytes(obj.model))
            prog["u_normalMatrix"].write(gl_bytes(obj.model[:3, :3] / scale))
            prog["u_cellSize"].value = tuple(float(x) for x in obj.volume.grid.cell_size)
            vao = gl.vertex_array(prog, [(self._cube, "3f 3f", "in_position", "in_normal"),
                                         (buf, "3f 1f/i", "in_cell", "in_seed")])
            try:
                vao.render(moderngl.TRIANGLES, vertices=36, instances=count)
            finally:
                vao.release()

    def _draw_text(self, image: np.ndarray, viewport: Sequence[int]) -> None:
        gl = self.ctx.gl
        h, w = image.shape[:2]
        digest = hash(image.tobytes())
        if self._text is None or self._text[0] != digest:
            if self._text is not None:
                self._text[1].release()
            tex = gl.texture((w, h), 4, np.ascontiguousarray(image).tobytes())
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._text = (digest, tex, (w, h))
        prog = self._program("overlay")
        prog["u_rect"].value = (8.0, 8.0, float(w), float(h))
        prog["u_viewport"].value = (float(viewport[2]), float(viewport[3]))
        self._text[1].use(0)
        prog["u_image"].value = 0
        gl.disable(moderngl.DEPTH_TEST)
        gl.enable(moderngl.BLEND)
        gl.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        vao = gl.vertex_array(prog, [(self._quad, "2f", "in_corner")])
        try:
            vao.render(moderngl.TRIANGLES, vertices=6)
        finally:
            vao.release()

    def read(self, target: moderngl.Framebuffer, viewport: Optional[tuple[int, int, int, int]] = None) -> np.ndarray:
        """(H, W, 3) uint8 of ``target`` within ``viewport``, row 0 at the top."""
        if viewport is None:
            viewport = (0, 0) + tuple(target.size)
        self.ctx.make_current()
        raw = target.read(viewport=viewport, components=3, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(viewport[3], viewport[2], 3)[::-1].copy()

    def release(self) -> None:
        self.ctx.make_current()
        for _, _, tex in self._octants.values():
            tex.release()
        for _, buf, _ in self._voxels.values():
            buf.release()
        if self._text is not None:
            self._text[1].release()
        self._cube.release()
        self._quad.release()
        self.renderer.release()
        self._octants.clear()
        self._voxels.clear()
