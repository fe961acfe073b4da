"""Stage 4 (GPU): encode the 8 swept values of each cell as a directed solid angle.

``W`` = mean of the 8 values; ``D = sum_o v_o * (-s_o)`` points toward the occluders;
the cell stores ``(D * W / max(|D|, DIRECTION_EPSILON), W)`` as RGBA32F. Also the packings
to the engine formats. ``aogpu.reference.encode`` is the numpy mirror.
"""

from __future__ import annotations

import moderngl
import numpy as np

from .gl.context import Context
from .gl.dispatch import dispatch_2d
from .gl.octants import octant_layout, read_array
from .grid import Grid


def encode(ctx: Context, grid: Grid, swept: moderngl.Texture3D) -> moderngl.Texture3D:
    """Encode the swept octant texture (:func:`aogpu.sweep.sweep`) into a new RGBA32F 3D
    texture with LINEAR filtering and CLAMP_TO_EDGE."""
    ctx.make_current()
    texture = ctx.gl.texture3d(grid.resolution, 4, dtype="f4")
    texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
    texture.repeat_x = texture.repeat_y = texture.repeat_z = False
    shader = ctx.compute("bake/encode.comp")
    shader["u_res"].value = grid.resolution
    shader["u_octant_step"].value = octant_layout(grid.resolution).step
    swept.bind_to_image(1, read=True, write=False)
    texture.bind_to_image(0, read=False, write=True)
    shader.run(*dispatch_2d((grid.n_cells + 63) // 64))
    ctx.gl.memory_barrier()
    return texture


def encode_to_buffer(ctx: Context, grid: Grid, swept: moderngl.Texture3D) -> moderngl.Buffer:
    """The same texels as :func:`encode`, into a buffer (16 bytes a cell, (z, y, x) order) for
    a bake that only reads the volume back: no 3D texture is made. On llvmpipe an image store
    into a 3D texture and reading it back both go through its tiled layout; this costs ~15%
    less in the encode and replaces the texture readback with a plain copy."""
    texels = ctx.gl.buffer(reserve=16 * grid.n_cells)
    shader = ctx.compute("bake/encode.comp", {"AO_ENCODE_TO_BUFFER": 1})
    shader["u_res"].value = grid.resolution
    shader["u_octant_step"].value = octant_layout(grid.resolution).step
    swept.bind_to_image(1, read=True, write=False)
    texels.bind_to_storage_buffer(2)
    shader.run(*dispatch_2d((grid.n_cells + 63) // 64))
    ctx.gl.memory_barrier()
    return texels


def read_volume(grid: Grid, texture: moderngl.Texture3D | moderngl.Buffer) -> np.ndarray:
    """The texture (or :func:`encode_to_buffer`'s buffer) as (nz, ny, nx, 4) float32."""
    return read_array(texture, grid.shape + (4,))


def pack_rgba16f(data: np.ndarray) -> np.ndarray:
    """(…, 4) float32 to float16 (RGBA16F). Values are in [-1, 1], far inside float16's range."""
    return np.asarray(data, dtype=np.float32).astype(np.float16)


def pack_rgba8(data: np.ndarray) -> np.ndarray:
    """(…, 4) float32 to uint8 UNORM: xyz as ``xyz * 0.5 + 0.5``, W as is, rounded to nearest."""
    d = np.asarray(data, dtype=np.float64)
    unorm = np.concatenate([d[..., :3] * 0.5 + 0.5, d[..., 3:4]], axis=-1)
    return np.rint(np.clip(unorm, 0.0, 1.0) * 255.0).astype(np.uint8)


def unpack_rgba8(packed: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pack_rgba8`, to float32."""
    unorm = np.asarray(packed, dtype=np.float32) / 255.0
    return np.concatenate([unorm[..., :3] * 2.0 - 1.0, unorm[..., 3:4]], axis=-1)
