"""Pictures of volumes: slice montages now; the offscreen renderer builds on this package."""

from .slices import slice_montage  # noqa: F401
