"""The WebGL2 sample (examples/webgl/) in headless Chromium, against aogpu's own evaluation.

Part of the default run (marker ``browser``). It needs Debian's ``chromium`` (``.ci/run``
installs it) and Playwright (in the ``test`` extra); without them it is skipped, except under
``CI=true``, where it fails.
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
from PIL import Image

from conftest import mesh_path

pytestmark = pytest.mark.browser

W, H = 256, 256


def _missing(message: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(message)  # CI must run the browser check, never skip it
    pytest.skip(message)


@pytest.fixture(scope="module")
def harness():
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        _missing("Playwright missing: pip install -e '.[test]'")
    import webgl_harness

    if not webgl_harness.Path(webgl_harness.CHROMIUM).exists():
        _missing(f"no Chromium at {webgl_harness.CHROMIUM}: apt-get install chromium (.ci/run installs it)")
    return webgl_harness


@pytest.fixture(scope="module")
def site(harness, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("webgl")
    volume = harness.prepare_data(mesh_path("plant2"), tmp / "data", resolution=32, encoding="rgba16f")
    with harness.serve(tmp / "data") as base, harness.browser(tmp / "profile") as context:
        yield harness, base, context, volume


def open_sample(site, **query):
    harness, base, context, _ = site
    url = harness.page_url(base, volume="/data/plant2.json", mesh="/data/plant2.obj", up="z", **query)
    page, messages = harness.open_page(context, url)
    state = page.evaluate("window.aogpu")
    assert state["error"] is None, state["error"]
    errors = [m for m in messages if m[0] in ("error", "pageerror")]
    assert not errors, errors  # shaders compiled, resources loaded, no WebGL errors
    return page, state


def canvas_pixels(page) -> np.ndarray:
    png = page.locator("canvas").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)


def expected_top_view(volume, ground_z: float) -> np.ndarray:
    """Visibility 1 - occlusion (H, W) at the ground points under each pixel centre of the top view.

    The page turns the z-up mesh to a y-up world with (x, y, z) -> (x, z, -y) and looks down
    -y orthographically over the volume's footprint, screen right = +x, screen up = -z: pixel
    (column i, row j) sees world (x0 + (i + 0.5) / W * (x1 - x0), *, z0 + (j + 0.5) / H * (z1 - z0)),
    i.e. object (x, -z_world, ground_z) with the ground's normal +z in object space.
    """
    lo, hi = volume.bounds
    x = lo[0] + (np.arange(W) + 0.5) / W * (hi[0] - lo[0])
    z_world = -hi[1] + (np.arange(H) + 0.5) / H * (hi[1] - lo[1])
    xx, zz = np.meshgrid(x, z_world)
    points = np.stack([xx.ravel(), -zz.ravel(), np.full(xx.size, ground_z)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    return (1.0 - volume.occlusion(points, normals)).reshape(H, W)


def test_top_view_matches_the_numpy_evaluation(site):
    _, _, _, volume = site
    page, state = open_sample(site, view="top-ao", w=W, h=H)
    ground_z = float(np.asarray(mesh_bounds())[0, 2])
    assert state["info"]["groundY"] == pytest.approx(ground_z, abs=1e-6)
    assert state["info"]["volumeFootprint"]["x"] == pytest.approx(volume.bounds[:, 0].tolist(), abs=1e-5)
    img = canvas_pixels(page)
    assert img.shape == (H, W, 3)
    assert np.all(img[..., 0] == img[..., 1]) and np.all(img[..., 1] == img[..., 2])  # grey
    want = expected_top_view(volume, ground_z) * 255.0
    assert want.min() < 255 * 0.7  # the plant really darkens its ground (not a blank comparison)
    diff = np.abs(img[..., 0] - want)
    print(f"top view vs numpy, in 8-bit steps: max {diff.max():.2f}, mean {diff.mean():.3f}, "
          f"p99 {np.percentile(diff, 99):.2f}; renderer {state['info']['renderer']}")
    # The canvas stores 8 bits, so rounding alone gives up to 0.5 steps (mean 0.25). A value
    # within float32 error of a .5 tie may round the other way, and the GPU's trilinear weights
    # may carry as few as 8 fractional bits (GL spec); one step (0.0039 in occlusion) allows
    # for both. Measured on SwiftShader: max 0.50, mean 0.25, i.e. rounding alone.
    assert diff.max() <= 1.0 and diff.mean() <= 0.3


def mesh_bounds():
    import aogpu

    return aogpu.load_mesh(mesh_path("plant2")).bounds


def test_ao_toggle_and_scene_view(site):
    page, state = open_sample(site, view="scene", w=480, h=320)
    on = canvas_pixels(page)
    page.locator("#ao").uncheck()
    page.wait_for_function("window.aogpu.frames >= 2")
    off = canvas_pixels(page)
    assert state["info"]["triangles"] == 3496
    darker = (off - on).mean(axis=-1)
    assert darker.min() >= -1.0          # AO only ever darkens (one step for rounding)
    assert (darker > 8).mean() > 0.02    # and visibly so over part of the picture
    page.close()
    top_off, _ = open_sample(site, view="top-ao", w=64, h=64, ao=0)
    assert np.all(canvas_pixels(top_off) == 255)  # AO off: the ground sees all the sky
