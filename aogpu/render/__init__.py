"""Pictures of volumes: the offscreen renderer (scene, renderer, figure) and slice montages.

``aogpu.render.scene`` describes what is drawn, ``aogpu.render.renderer.Renderer`` draws it
on the headless context, ``aogpu.render.figure.figure`` makes the five-panel figure that
``aogpu render`` writes.
"""



def __getattr__(name: str):
    # ``aogpu.render.slice_montage`` on first use: slices imports PIL (~15 ms), which the
    # ``aogpu`` command line would otherwise pay for at every start just to list ``--up``.
    if name == "slice_montage":
        from .slices import slice_montage

        return slice_montage
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
