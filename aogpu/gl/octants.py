"""Per-octant cell values (seeds, swept values): one texel order for the 8 octants side by side.

The voxeliser and the sweep keep 8 values per cell. Octant ``o``'s cell ``(x, y, z)`` is texel
``(x, y, z) + o * step`` of one 3D texture, the octants stacked along the grid's shortest axis
(z on a tie, so a cubic grid reads back as ``(8, nz, ny, nx)`` with no transpose). The
voxeliser's seed buffer holds the same texels in the same order (x fastest), so copying it into
the sweep's texture is one upload on the device. Shaders see ``u_octant_step``
(``shaders/bake/octant_texels.glsl``).

Why textures: on llvmpipe every storage-buffer access is a loop over the SIMD lanes with a
bounds check, while image loads and stores are straight-line gathers. The sweep's up to 5 reads
and 1 write a cell ran 2-2.6x faster as image operations (bunny, 64^3 and 128^3, bit-identical;
BENCHMARKS.md, issue 12). The voxeliser stays on a buffer: its atomic max was 1.5-3x slower on
an image.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import moderngl
import numpy as np

from ..errors import GridError
from ..grid import N_OCTANTS

#: moderngl texture dtypes the octant textures use: float values (swept), uint (the seeds'
#: float bits) and int (the distance propagation's packed cells).
DTYPES = ("f4", "u4", "i4")
_CLEAR_FORMATS = {"f4": (0x1903, 0x1406), "u4": (0x8D94, 0x1405), "i4": (0x8D94, 0x1404)}
#: glClearTexImage(texture, level, format, type, data)
_CLEAR_TEX_IMAGE = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int, ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p)


@dataclass(frozen=True)
class OctantLayout:
    """Where each octant's cells sit in the stacked texture of a ``(nx, ny, nz)`` grid."""

    resolution: tuple[int, int, int]
    axis: int  # 0, 1, 2: x, y or z, the axis the 8 octants are stacked along

    @property
    def step(self) -> tuple[int, int, int]:
        """Texel offset (x, y, z) from one octant to the next."""
        return tuple(n if a == self.axis else 0 for a, n in enumerate(self.resolution))

    @property
    def size(self) -> tuple[int, int, int]:
        """Texture size (width, height, depth)."""
        return tuple(n * (N_OCTANTS if a == self.axis else 1) for a, n in enumerate(self.resolution))

    def octants(self, texels: np.ndarray) -> np.ndarray:
        """The texture's texels, as read back (depth, height, width), to (8, nz, ny, nx), C order
        (a view of ``texels`` when the octants are stacked along z, else a copy)."""
        nx, ny, nz = self.resolution
        if self.axis == 2:
            return texels.reshape(N_OCTANTS, nz, ny, nx)
        if self.axis == 1:
            return np.ascontiguousarray(texels.reshape(nz, N_OCTANTS, ny, nx).transpose(1, 0, 2, 3))
        return np.ascontiguousarray(texels.reshape(nz, ny, N_OCTANTS, nx).transpose(2, 0, 1, 3))

    def texels(self, octants: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`octants`: (8, nz, ny, nx) to the texture's texel order, contiguous."""
        a = np.asarray(octants)
        if self.axis == 2:
            return np.ascontiguousarray(a)
        if self.axis == 1:
            return np.ascontiguousarray(a.transpose(1, 0, 2, 3))
        return np.ascontiguousarray(a.transpose(1, 2, 0, 3))


def octant_layout(resolution: tuple[int, int, int]) -> OctantLayout:
    """The layout for a grid: octants stacked along its shortest axis, z first on a tie."""
    res = tuple(int(n) for n in resolution)
    axis = min((2, 1, 0), key=lambda a: res[a])
    return OctantLayout(res, axis)


def check_octant_layout(resolution: tuple[int, int, int], max_texture_size: int) -> None:
    """Raise :class:`GridError` when the stacked texture exceeds ``GL_MAX_3D_TEXTURE_SIZE``."""
    layout = octant_layout(resolution)
    if max(layout.size) > max_texture_size:
        axis = "xyz"[layout.axis]
        raise GridError(
            f"a grid of {resolution[0]}x{resolution[1]}x{resolution[2]} keeps its 8 octants side by side "
            f"along {axis} in a texture {layout.size[layout.axis]} texels long, above this device's "
            f"largest 3D texture ({max_texture_size}); make the shortest axis at most "
            f"{max_texture_size // N_OCTANTS} cells"
        )


def octant_texture(ctx, resolution: tuple[int, int, int], dtype: str = "f4",
                   clear: bool = True) -> moderngl.Texture3D:
    """A new stacked texture (one channel of ``dtype``, see :data:`DTYPES`), every texel 0
    unless ``clear`` is false (then undefined: for a pass that writes every texel).

    ``ctx`` is an :class:`aogpu.gl.context.Context`."""
    if dtype not in DTYPES:
        raise ValueError(f"octant textures hold one of {DTYPES}, not {dtype!r}")
    texture = ctx.gl.texture3d(octant_layout(resolution).size, 1, dtype=dtype)
    if clear:
        clear_texture(ctx, texture)
    return texture


def scratch_octant_texture(ctx, role: str, resolution: tuple[int, int, int], dtype: str = "f4",
                           clear: bool = True) -> moderngl.Texture3D:
    """The context's reusable stacked texture for ``role`` (:meth:`Context.scratch`), every
    texel 0 unless ``clear`` is false (then the last user's values)."""
    size = octant_layout(resolution).size
    texture = ctx.scratch(role, (size, dtype), lambda: octant_texture(ctx, resolution, dtype, clear=False))
    if clear:
        clear_texture(ctx, texture)
    return texture


def upload_octants(ctx, resolution: tuple[int, int, int], octants: np.ndarray,
                   dtype: str = "f4") -> moderngl.Texture3D:
    """A new stacked texture holding (8, nz, ny, nx) float values (for "u4", their bits:
    seeds as the voxeliser writes them)."""
    values = np.ascontiguousarray(octants, dtype=np.float32)
    texture = octant_texture(ctx, resolution, dtype, clear=False)
    texture.write(octant_layout(resolution).texels(values).tobytes())
    return texture


def read_octants(texture: moderngl.Texture3D, resolution: tuple[int, int, int],
                 dtype: type = np.float32) -> np.ndarray:
    """The texture as (8, nz, ny, nx) ``dtype`` (a "u4" texture's bits read as float32 are the
    seeds' values)."""
    return octant_layout(resolution).octants(read_array(texture, (int(np.prod(texture.size)),), dtype))


def read_array(source: moderngl.Buffer | moderngl.Texture3D, shape: tuple[int, ...],
               dtype: type = np.float32) -> np.ndarray:
    """A buffer's or texture's bytes as a new array, read straight into it: ``read()`` then a
    copy was 5x slower (128³: 28 ms against 5 ms for a volume's 32 MiB)."""
    out = np.empty(shape, dtype=dtype)
    source.read_into(out)
    return out


def clear_texture(ctx, texture: moderngl.Texture3D, bits: int = 0) -> None:
    """Set every texel of a one-channel 4-byte texture to the 32-bit word ``bits`` (default 0;
    -1 and ``0xFFFFFFFF`` are the same word): ``glClearTexImage`` where the context can name
    it (EGL, OSMesa), else an upload from a filled buffer (a window's context)."""
    word = (int(bits) & 0xFFFFFFFF).to_bytes(4, "little")
    address = ctx.gl_function("glClearTexImage")
    if address:
        clear = _CLEAR_TEX_IMAGE(address)
        value = (ctypes.c_uint32 * 4)(int.from_bytes(word, "little"))
        fmt, kind = _CLEAR_FORMATS[texture.dtype]  # GL_RED(_INTEGER), GL_FLOAT / (UNSIGNED_)INT
        clear(texture.glo, 0, fmt, kind, ctypes.cast(value, ctypes.c_void_p))
        return
    filled = ctx.gl.buffer(reserve=4 * int(np.prod(texture.size)))
    try:
        filled.clear(chunk=word)
        texture.write(filled)
    finally:
        filled.release()
