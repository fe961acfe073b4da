"""On-screen text without a GUI toolkit: Pillow draws the lines into an RGBA image, the
viewer shows it as a textured rectangle (works on a headless context too)."""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

#: Text colours (display sRGB, 0-255).
WHITE = (245, 245, 245)
ERROR = (255, 120, 110)
DIM = (200, 210, 225)

#: Panel background, RGBA: dark and translucent so the scene shows through.
BACKGROUND = (16, 18, 24, 170)


@lru_cache(maxsize=4)
def font(size: int = 14) -> ImageFont.ImageFont:
    """Pillow's bundled font at ``size`` pixels (FreeType when Pillow has it, else the bitmap one)."""
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font only
        return ImageFont.load_default()


def text_panel(lines: Sequence[tuple[str, tuple[int, int, int]]], size: int = 14,
               padding: int = 6) -> np.ndarray:
    """(H, W, 4) uint8 premultiplied RGBA of ``lines`` = (text, colour) on the translucent
    background, row 0 at the top; (0, 0, 4) for no lines. A tab splits a line into two
    columns, the second aligned across all lines (the font is proportional)."""
    if not lines:
        return np.zeros((0, 0, 4), np.uint8)
    f = font(size)
    step = size + 4
    probe = ImageDraw.Draw(Image.new("RGBA", (1, 1)))
    firsts = [text.split("\t")[0] for text, _ in lines if "\t" in text]
    column = max((int(probe.textlength(t, font=f)) for t in firsts), default=0) + 2 * size

    def length(text: str) -> int:
        if "\t" not in text:
            return int(probe.textlength(text, font=f))
        return column + int(probe.textlength(text.split("\t", 1)[1], font=f))

    width = max(length(text) for text, _ in lines) + 2 * padding
    height = step * len(lines) + 2 * padding
    image = Image.new("RGBA", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(image)
    for i, (text, colour) in enumerate(lines):
        y = padding + i * step
        first, tab, second = text.partition("\t")
        draw.text((padding, y), first, font=f, fill=colour + (255,))
        if tab:
            draw.text((padding + column, y), second, font=f, fill=colour + (255,))
    rgba = np.asarray(image, dtype=np.float32)
    rgba[..., :3] *= rgba[..., 3:] / 255.0          # premultiply for (ONE, ONE_MINUS_SRC_ALPHA)
    return np.rint(rgba).astype(np.uint8)
