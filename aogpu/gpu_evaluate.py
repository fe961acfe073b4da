"""Run the GLSL AO library on the GPU for arrays of inputs (tests and benchmarks use it)."""

from __future__ import annotations

import moderngl
import numpy as np

from .encode import dispatch_2d
from .gl.context import Context


def _run(ctx: Context, mode: int, first: np.ndarray, normals: np.ndarray,
         texture: moderngl.Texture3D | None = None) -> np.ndarray:
    n = len(first)
    packed = np.zeros((n, 2, 4), dtype=np.float32)
    packed[:, 0, : first.shape[1]] = first
    packed[:, 1, :3] = normals
    shader = ctx.compute("tools/evaluate_points.comp", {"EVAL_MODE": mode})
    inputs = ctx.gl.buffer(packed.tobytes())
    outputs = ctx.gl.buffer(reserve=4 * max(n, 1))
    try:
        inputs.bind_to_storage_buffer(0)
        outputs.bind_to_storage_buffer(1)
        if texture is not None:
            texture.use(0)
            shader["u_volume"].value = 0
        shader["u_count"].value = n
        shader.run(*dispatch_2d((n + 63) // 64))
        ctx.gl.memory_barrier()
        return np.frombuffer(outputs.read(), dtype=np.float32)[:n].copy()
    finally:
        inputs.release()
        outputs.release()


def directed_occlusion_gpu(ctx: Context, dsa: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """GLSL ``aoDirectedOcclusion`` for ``dsa`` (N, 4) and ``normals`` (N, 3); returns (N,) float32."""
    return _run(ctx, 0, np.asarray(dsa, np.float32), np.asarray(normals, np.float32))


def volume_occlusion_gpu(ctx: Context, data: np.ndarray, bounds: np.ndarray, points: np.ndarray,
                         normals: np.ndarray) -> np.ndarray:
    """GLSL ``aoVolumeOcclusionLocal`` on an RGBA32F texture made from ``data`` (nz, ny, nx, 4)."""
    nz, ny, nx = data.shape[:3]
    ctx.make_current()
    tex = ctx.gl.texture3d((nx, ny, nz), 4, np.ascontiguousarray(data, np.float32).tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    try:
        bounds = np.asarray(bounds, np.float64)
        uvw = (np.asarray(points, np.float64) - bounds[0]) / (bounds[1] - bounds[0])
        return _run(ctx, 1, uvw.astype(np.float32), np.asarray(normals, np.float32), tex)
    finally:
        tex.release()
