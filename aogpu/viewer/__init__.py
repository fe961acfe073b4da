"""The real-time viewer (``aogpu view``): :mod:`~aogpu.viewer.state` holds every interaction
as a method and needs no window, :mod:`~aogpu.viewer.draw` draws a state through the offscreen
renderer plus overlays, :mod:`~aogpu.viewer.app` is the moderngl-window window."""

from .state import ViewerState  # noqa: F401
