"""Golden-image tests: rendered scenes against reference PNGs in tests/golden/.

Tolerance (8-bit RGB, 256x192): the mean absolute difference over all pixels and channels is
at most 1.0 (1/255), and at most 0.5% of the pixels differ by more than 8 in any channel.
That absorbs rasteriser and driver rounding, not a changed bake or shading.

On a failure the actual image, the reference and an amplified difference (x8) are written to
tests/output/ (gitignored). References are regenerated only with AOGPU_REGEN_GOLDEN=1:

    AOGPU_REGEN_GOLDEN=1 python -m pytest tests/test_golden.py

then look at every regenerated image before committing it. A deliberate change to the bake or
the library (e.g. the accuracy work) changes these images, and they must be regenerated.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from aogpu import bake, load_mesh
from aogpu.models import demo_model
from aogpu.render.figure import View, standard_scene
from aogpu.render.renderer import Renderer, to_uint8
from aogpu.render.scene import SceneObject, placement
from aogpu.render.transforms import rotation, scaling, translation

from conftest import mesh_path

GOLDEN = Path(__file__).parent / "golden"
OUTPUT = Path(__file__).parent / "output"
SIZE = (256, 192)
MEAN_ABS_MAX = 1.0          # 8-bit levels, mean over pixels and channels
PIXEL_DIFF = 8              # a pixel is "off" when a channel differs by more than this
OFF_FRACTION_MAX = 0.005
REGEN = os.environ.get("AOGPU_REGEN_GOLDEN", "") not in ("", "0")


def compare(name: str, actual: np.ndarray) -> None:
    path = GOLDEN / f"{name}.png"
    if REGEN:
        GOLDEN.mkdir(exist_ok=True)
        Image.fromarray(actual).save(path, optimize=True)
        return
    assert path.is_file(), f"no reference {path}; create it with AOGPU_REGEN_GOLDEN=1 and look at it"
    expected = np.asarray(Image.open(path).convert("RGB"))
    assert expected.shape == actual.shape, f"{name}: reference is {expected.shape}, render is {actual.shape}"
    diff = np.abs(actual.astype(int) - expected.astype(int))
    mean_abs = diff.mean()
    off = (diff.max(axis=2) > PIXEL_DIFF).mean()
    if mean_abs > MEAN_ABS_MAX or off > OFF_FRACTION_MAX:
        OUTPUT.mkdir(exist_ok=True)
        Image.fromarray(actual).save(OUTPUT / f"{name}-actual.png")
        Image.fromarray(expected).save(OUTPUT / f"{name}-expected.png")
        Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(OUTPUT / f"{name}-diff.png")
        pytest.fail(f"{name}: mean abs diff {mean_abs:.3f} (max {MEAN_ABS_MAX}), {off:.2%} of pixels "
                    f"off by > {PIXEL_DIFF} (max {OFF_FRACTION_MAX:.1%}); see {OUTPUT}/{name}-*.png")


@pytest.fixture(scope="module")
def renderer(ctx):
    with Renderer(SIZE, ctx) as r:
        yield r


# Every view is spelled out, so changing the CLI's defaults does not move the references.
FIGURE_VIEW = View(azimuth=35.0, elevation=25.0, distance=1.1, fov_y=30.0, up="auto")


def single(ctx, mesh, view=FIGURE_VIEW):
    volume = bake(mesh, 32, context=ctx)
    scene, _ = standard_scene(mesh, volume, view, SIZE[0] / SIZE[1])
    return scene


def test_golden_plant2(ctx, renderer):
    scene = single(ctx, load_mesh(mesh_path("plant2")))
    compare("plant2", to_uint8(renderer.render(scene)))


def test_golden_plant2_ao_term(ctx, renderer):
    scene = single(ctx, load_mesh(mesh_path("plant2")))
    compare("plant2-ao-term", to_uint8(renderer.render(scene, output="ao")))


def test_golden_fandisk(ctx, renderer):
    scene = single(ctx, load_mesh(mesh_path("fandisk")), View(azimuth=20.0, elevation=30.0, distance=1.1))
    compare("fandisk", to_uint8(renderer.render(scene)))


def test_golden_demo_model_fast_form_factor(ctx, renderer):
    scene = single(ctx, load_mesh(demo_model()))
    compare("demo-fast", to_uint8(renderer.render(scene, form_factor="fast")))


def test_golden_two_moving_objects(ctx, renderer):
    # Two volumes over one ground, one object turned, scaled and moved after its bake.
    teapot = load_mesh(mesh_path("teapot"))
    spot = load_mesh(mesh_path("spot"))
    scene = single(ctx, teapot, View(azimuth=35.0, elevation=30.0, distance=1.35))
    spot_volume = bake(spot, 32, context=ctx)
    model = translation((3.2, 0.0, 1.2)) @ rotation((0, 1, 0), -120.0) @ scaling(2.2) @ placement(spot, "y")
    scene.objects.append(SceneObject(spot, spot_volume, model, albedo=(0.6, 0.66, 0.78)))
    compare("two-objects", to_uint8(renderer.render(scene)))
