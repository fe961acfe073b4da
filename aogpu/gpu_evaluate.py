"""Run the GLSL AO library on the GPU for arrays of inputs (tests and benchmarks use it)."""

from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

from .evaluate import BOUNCE_LOBES, FORM_FACTORS
from .gl.dispatch import dispatch_2d
from .gl.context import Context


def _library_defines(form_factor: str, border_fade_texels: Optional[float] = None,
                     normal_offset_texels: Optional[float] = None) -> dict:
    """``#define``s of ``shaders/lib/ao_volume.glsl``; None keeps the library's default."""
    defines = {"AO_FORM_FACTOR": FORM_FACTORS.index(form_factor)} if form_factor != "exact" else {}
    if border_fade_texels is not None:
        defines["AO_BORDER_FADE_TEXELS"] = f"{float(border_fade_texels)!r}"
    if normal_offset_texels is not None:
        defines["AO_NORMAL_OFFSET_TEXELS"] = f"{float(normal_offset_texels)!r}"
    return defines


def _run(ctx: Context, mode: int, first: np.ndarray, normals: np.ndarray,
         texture: moderngl.Texture3D | None = None, defines: Optional[dict] = None,
         world_to_volume: Optional[np.ndarray] = None, channels: int = 1,
         program: str = "tools/evaluate_points.comp", vec3s: Optional[dict] = None) -> np.ndarray:
    """Run one evaluation probe over N points: ``first`` (N, <=4) and ``normals`` (N, 3) in,
    (N,) or (N, channels) float32 out. ``vec3s`` sets vec3 uniforms the probe still has
    (a mode may compile some away)."""
    n = len(first)
    packed = np.zeros((n, 2, 4), dtype=np.float32)
    packed[:, 0, : first.shape[1]] = first
    packed[:, 1, :3] = normals
    shader = ctx.compute(program, {"EVAL_MODE": mode, **(defines or {})})
    ctx.make_current()
    inputs = ctx.gl.buffer(packed.tobytes())
    outputs = ctx.gl.buffer(reserve=4 * channels * max(n, 1))
    try:
        inputs.bind_to_storage_buffer(0)
        outputs.bind_to_storage_buffer(1)
        if texture is not None:
            texture.use(0)
            shader["u_volume"].value = 0
        if world_to_volume is not None:
            # moderngl takes matrices column-major: the bytes of the transpose.
            shader["u_worldToVolume"].write(np.asarray(world_to_volume, np.float32).T.tobytes())
        for name, value in (vec3s or {}).items():
            member = shader.get(name, None)
            if member is not None:
                member.value = tuple(float(v) for v in np.broadcast_to(np.asarray(value, float), (3,)))
        shader["u_count"].value = n
        shader.run(*dispatch_2d((n + 63) // 64))
        ctx.gl.memory_barrier()
        out = np.frombuffer(outputs.read(), dtype=np.float32)[: n * channels].copy()
        return out if channels == 1 else out.reshape(n, channels)
    finally:
        inputs.release()
        outputs.release()


def directed_occlusion_gpu(ctx: Context, dsa: np.ndarray, normals: np.ndarray,
                           form_factor: str = "exact") -> np.ndarray:
    """GLSL ``aoDirectedOcclusion`` for ``dsa`` (N, 4) and ``normals`` (N, 3); returns (N,) float32."""
    return _run(ctx, 0, np.asarray(dsa, np.float32), np.asarray(normals, np.float32),
                defines=_library_defines(form_factor, None))


def cap_form_factor_gpu(ctx: Context, cos_theta: np.ndarray, cos_alpha: np.ndarray,
                        form_factor: str = "exact") -> np.ndarray:
    """GLSL ``aoCapFormFactor`` at (N,) pairs; returns (N,) float32."""
    first = np.stack([cos_theta, cos_alpha], axis=1).astype(np.float32)
    return _run(ctx, 4, first, np.zeros((len(first), 3), np.float32),
                defines=_library_defines(form_factor, None))


def volume_texture(ctx: Context, data: np.ndarray) -> moderngl.Texture3D:
    """The texture the library expects: RGBA32F from ``data`` (nz, ny, nx, 4), LINEAR, CLAMP_TO_EDGE."""
    nz, ny, nx = data.shape[:3]
    ctx.make_current()
    tex = ctx.gl.texture3d((nx, ny, nz), 4, np.ascontiguousarray(data, np.float32).tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    return tex


def volume_occlusion_gpu(ctx: Context, data: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                         normals: np.ndarray, form_factor: str = "exact",
                         border_fade_texels: Optional[float] = None,
                         normal_offset_texels: Optional[float] = None) -> np.ndarray:
    """GLSL ``aoVolumeOcclusionLocal`` on an RGBA32F texture made from ``data`` (nz, ny, nx, 4).

    ``border_fade_texels`` / ``normal_offset_texels`` None keep the library's defaults.
    """
    tex = volume_texture(ctx, data)
    try:
        bounds = np.asarray(bounds, np.float64)
        uvw = (np.asarray(points, np.float64) - bounds[0]) / (bounds[1] - bounds[0])
        return _run(ctx, 1, uvw.astype(np.float32), np.asarray(normals, np.float32), tex,
                    defines=_library_defines(form_factor, border_fade_texels, normal_offset_texels))
    finally:
        tex.release()


def volume_occlusion_world_gpu(ctx: Context, data: np.ndarray, world_to_volume: np.ndarray,
                               points: np.ndarray, normals: np.ndarray, form_factor: str = "exact",
                               border_fade_texels: Optional[float] = None,
                               normal_offset_texels: Optional[float] = None) -> np.ndarray:
    """GLSL ``aoVolumeOcclusion`` (the engine entry point) at world ``points`` (N, 3)."""
    tex = volume_texture(ctx, data)
    try:
        return _run(ctx, 2, np.asarray(points, np.float32), np.asarray(normals, np.float32), tex,
                    defines=_library_defines(form_factor, border_fade_texels, normal_offset_texels),
                    world_to_volume=world_to_volume)
    finally:
        tex.release()


def object_normals_gpu(ctx: Context, world_to_volume: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """GLSL ``aoObjectNormal`` for world ``normals`` (N, 3); returns (N, 3) float32."""
    n = np.asarray(normals, np.float32)
    out = _run(ctx, 3, np.zeros((len(n), 3), np.float32), n, world_to_volume=world_to_volume,
               channels=4)
    return out[:, :3]


# -- the first bounce (shaders/lib/ao_bounce.glsl) ---------------------------------------------
def _bounce_defines(lobe: str, form_factor: str) -> dict:
    defines = _library_defines(form_factor)
    if lobe != BOUNCE_LOBES[0]:
        defines["AO_BOUNCE_LOBE"] = BOUNCE_LOBES.index(lobe)
    return defines


def _run_bounce(ctx: Context, mode: int, first: np.ndarray, normals: np.ndarray, light, up,
                albedo=(1.0, 1.0, 1.0), light_color=(1.0, 1.0, 1.0), sky_color=(1.0, 1.0, 1.0),
                data: Optional[np.ndarray] = None, world_to_volume: Optional[np.ndarray] = None,
                lobe: str = "sphere", form_factor: str = "exact") -> np.ndarray:
    ctx.make_current()
    tex = volume_texture(ctx, data) if data is not None else None
    try:
        return _run(ctx, mode, first, normals, tex, _bounce_defines(lobe, form_factor), world_to_volume,
                    channels=4, program="tools/evaluate_bounce.comp",
                    vec3s={"u_light": light, "u_up": up, "u_albedo": albedo, "u_lightColor": light_color,
                           "u_skyColor": sky_color})
    finally:
        if tex is not None:
            tex.release()


def directed_bounce_lobes_gpu(ctx: Context, dsa: np.ndarray, light, up, lobe: str = "sphere") -> np.ndarray:
    """GLSL ``aoDirectedBounceLobes`` for ``dsa`` (N, 4) and one light / up (3,); (N, 2) float32."""
    dsa = np.asarray(dsa, np.float32)
    return _run_bounce(ctx, 0, dsa, np.zeros((len(dsa), 3), np.float32), light, up, lobe=lobe)[:, :2]


def volume_bounce_gpu(ctx: Context, data: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                      normals: np.ndarray, light, up, albedo, light_color, sky_color,
                      lobe: str = "sphere", form_factor: str = "exact") -> np.ndarray:
    """GLSL ``aoVolumeBounceLocal`` on an RGBA32F texture of ``data``; (N, 3) float32."""
    bounds = np.asarray(bounds, np.float64)
    uvw = (np.asarray(points, np.float64) - bounds[0]) / (bounds[1] - bounds[0])
    return _run_bounce(ctx, 1, uvw.astype(np.float32), np.asarray(normals, np.float32), light, up, albedo,
                       light_color, sky_color, data=data, lobe=lobe, form_factor=form_factor)[:, :3]


def volume_bounce_world_gpu(ctx: Context, data: np.ndarray, world_to_volume: np.ndarray, points: np.ndarray,
                            normals: np.ndarray, light, up, albedo, light_color, sky_color,
                            lobe: str = "sphere", form_factor: str = "exact") -> np.ndarray:
    """GLSL ``aoVolumeBounce`` (the engine entry point) at world ``points`` (N, 3); (N, 3) float32."""
    return _run_bounce(ctx, 2, np.asarray(points, np.float32), np.asarray(normals, np.float32), light, up,
                       albedo, light_color, sky_color, data=data, world_to_volume=world_to_volume,
                       lobe=lobe, form_factor=form_factor)[:, :3]


def volume_bounce_occlusion_world_gpu(ctx: Context, data: np.ndarray, world_to_volume: np.ndarray,
                                      points: np.ndarray, normals: np.ndarray, light, up, albedo, light_color,
                                      sky_color, lobe: str = "sphere", form_factor: str = "exact") -> np.ndarray:
    """GLSL ``aoVolumeBounceOcclusion`` at world ``points`` (N, 3): (N, 4) float32, bounce RGB and AO."""
    return _run_bounce(ctx, 3, np.asarray(points, np.float32), np.asarray(normals, np.float32), light, up,
                       albedo, light_color, sky_color, data=data, world_to_volume=world_to_volume,
                       lobe=lobe, form_factor=form_factor)
def volume_distance_gpu(ctx: Context, field: np.ndarray, world_to_volume: np.ndarray, points: np.ndarray,
                        mesh_to_world: "float | np.ndarray" = 1.0) -> np.ndarray:
    """GLSL ``aoVolumeDistanceScaled`` on an R32F texture made from ``field`` (nz, ny, nx)."""
    f = np.ascontiguousarray(field, np.float32)
    nz, ny, nx = f.shape
    ctx.make_current()
    tex = ctx.gl.texture3d((nx, ny, nz), 1, f.tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    try:
        p = np.asarray(points, np.float32).reshape(-1, 3)
        first = np.concatenate([p, np.broadcast_to(np.float32(mesh_to_world), (len(p),))[:, None]], axis=1)
        return _run(ctx, 5, first.astype(np.float32), np.zeros((len(p), 3), np.float32), tex,
                    world_to_volume=world_to_volume)
    finally:
        tex.release()
