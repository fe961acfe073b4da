"""A PNG montage of a volume's slices (CPU only, Pillow)."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image

from ..volume import AOVolume


def slice_montage(volume: AOVolume, axis: str = "z", scale: int = 4, columns: int = 0) -> Image.Image:
    """Every slice across ``axis``: occlusion ``W`` as darkness (top block) and the direction
    toward the occluders as colour ``xyz * 0.5 + 0.5`` (bottom block). Returns an RGB image."""
    axes = {"x": 2, "y": 1, "z": 0}
    if axis not in axes:
        raise ValueError(f"axis must be one of x, y, z, not {axis!r}")
    data = np.moveaxis(volume.data, axes[axis], 0)  # (slices, rows, cols, 4)
    n = data.shape[0]
    cols = columns or int(math.ceil(math.sqrt(n)))
    rows = int(math.ceil(n / cols))
    h, w = data.shape[1] * scale, data.shape[2] * scale
    gap = max(1, scale // 2)
    canvas = np.full((2 * rows * (h + gap) + gap, cols * (w + gap) + gap, 3), 40, dtype=np.uint8)
    for i in range(n):
        r, c = divmod(i, cols)
        # Row 0 of an image is its top, so flip to put the slice's low index at the bottom.
        s = data[i, ::-1]
        gray = np.rint((1.0 - s[..., 3]) * 255).astype(np.uint8)
        color = np.rint((s[..., :3] * 0.5 + 0.5) * 255).astype(np.uint8)
        for block, img in ((0, np.repeat(gray[..., None], 3, axis=-1)), (1, color)):
            big = img.repeat(scale, axis=0).repeat(scale, axis=1)
            y0 = gap + (block * rows + r) * (h + gap)
            x0 = gap + c * (w + gap)
            canvas[y0:y0 + h, x0:x0 + w] = big
    return Image.fromarray(canvas, "RGB")
