"""Pictures of volumes: the offscreen renderer (scene, renderer, figure) and slice montages.

``aogpu.render.scene`` describes what is drawn, ``aogpu.render.renderer.Renderer`` draws it
on the headless context, ``aogpu.render.figure.figure`` makes the five-panel figure that
``aogpu render`` writes.
"""

from .slices import slice_montage  # noqa: F401
