"""Resources under load: GL objects released, resident memory flat, contexts independent,
and the library usable without any GL.

Memory figures are measured (VmRSS from /proc), never timed; the bounds are generous
multiples of what one bake allocates, so a per-bake leak fails while allocator noise passes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import moderngl
import numpy as np
import pytest
import trimesh

import aogpu
from aogpu.gl.context import MAX_KEPT
from aogpu.gl.dispatch import CELL_GROUP, cell_groups
from aogpu.gl.shaders import shader_root
from aogpu.render.renderer import Renderer
from aogpu.render.scene import Camera, Scene, SceneObject

from robust_helpers import assert_volume_valid, rss_bytes
from conftest import REPO, mesh_path

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")

_FACTORIES = ("buffer", "texture", "texture3d", "texture_array", "texture_cube", "vertex_array",
              "simple_vertex_array", "framebuffer", "empty_framebuffer", "renderbuffer",
              "depth_renderbuffer", "sampler", "query", "scope")


class GLObjectLog:
    """Wraps a moderngl context's object factories and records every object they make."""

    def __init__(self, gl: moderngl.Context) -> None:
        self.gl = gl
        self.objects: list = []
        self._saved = {}
        for name in _FACTORIES:
            original = getattr(gl, name, None)
            if original is None:
                continue
            self._saved[name] = original
            setattr(gl, name, self._wrap(original))

    def _wrap(self, factory):
        def make(*args, **kw):
            obj = factory(*args, **kw)
            self.objects.append(obj)
            return obj
        return make

    def live(self) -> list:
        return [o for o in self.objects if not isinstance(o.mglo, moderngl.InvalidObject)]

    def restore(self) -> None:
        for name in self._saved:
            delattr(self.gl, name)  # back to the class's method


MIXED_RESOLUTIONS = [1, 2, 3, 5, 8, 13, 16, 24, 32, (17, 33, 9), (40, 8, 12), (1, 30, 2), (9, 9, 41)]


def mixed_inputs(n: int, seed: int = 0):
    """``n`` (mesh, resolution, options) triples: shared meshes, primitives and random soups."""
    rng = np.random.default_rng(seed)
    meshes = [aogpu.load_mesh(mesh_path("spot")), aogpu.load_mesh(mesh_path("fandisk"))]
    sphere = trimesh.creation.icosphere(2)
    meshes.append(aogpu.load_mesh((sphere.vertices, sphere.faces)))
    for _ in range(3):
        v = rng.uniform(-1, 1, (30, 3))
        meshes.append(aogpu.load_mesh((v, rng.integers(0, 30, (10, 3)))))
    for i in range(n):
        res = MIXED_RESOLUTIONS[rng.integers(len(MIXED_RESOLUTIONS))]
        opts = dict(two_sided=bool(rng.integers(2)), keep_octants=bool(rng.integers(2)),
                    combine=["willmott", "average", "max"][rng.integers(3)])
        yield meshes[rng.integers(len(meshes))], res, opts


def warm_up(ctx) -> None:
    """Bake every shader variant the mixed inputs can need, plus a few of each size."""
    mesh = aogpu.load_mesh(mesh_path("spot"))
    for res in MIXED_RESOLUTIONS:
        for combine in ("willmott", "average", "max"):
            for two_sided in (False, True):
                aogpu.bake(mesh, res, combine=combine, two_sided=two_sided, context=ctx)


def bake_many(ctx, n: int, warmup: int) -> dict:
    """Bake ``n`` mixed volumes; returns GL object counts and RSS (bytes) after warm-up."""
    warm_up(ctx)
    log = GLObjectLog(ctx.gl)
    try:
        rss_after_warmup = None
        programs_after_warmup = len(ctx._programs)
        rss_samples = []
        for i, (mesh, res, opts) in enumerate(mixed_inputs(n)):
            vol = aogpu.bake(mesh, res, context=ctx, **opts)
            if i % 50 == 0:
                assert_volume_valid(vol.data, vol.octants)
            del vol
            # Every object a bake makes is released when it returns, except the upload of a
            # prepared mesh, which the context keeps for the next bake (at most MAX_KEPT).
            kept = kept_objects(ctx)
            live = [o for o in log.live() if id(o) not in kept]
            assert not live, f"bake {i} left {len(live)} GL objects alive"
            assert len(ctx._kept) <= MAX_KEPT
            if i + 1 == warmup:
                rss_after_warmup = rss_bytes()
            if i + 1 >= warmup and (i + 1) % 25 == 0:
                rss_samples.append(rss_bytes())
        return dict(made=len(log.objects), rss_warm=rss_after_warmup, rss_end=rss_bytes(),
                    rss_max=max(rss_samples), programs_warm=programs_after_warmup,
                    programs_end=len(ctx._programs))
    finally:
        log.restore()


def kept_objects(ctx) -> set:
    """ids of the GL objects the context keeps between bakes: mesh uploads (Context.keep) and
    the sweep's and the solid-angle stage's working memory (Context.scratch, one a role,
    replaced when the size changes)."""
    kept = {id(b) for _, upload in ctx._kept.values() for b in upload.buffers.values()}
    return kept | {id(resource) for _, resource in ctx._scratch.values()}


def check_flat(stats: dict, n: int) -> None:
    # Every bake made GL objects (coverage's two buffers and the encoded texels; the upload
    # unless kept) and released them. The sweep's textures are the context's (kept_objects).
    assert stats["made"] >= 3 * n
    # Programs are compiled once per (shader, defines) and then reused.
    assert stats["programs_end"] == stats["programs_warm"]
    # Flat: the mixed bakes average ~0.3 MiB of arrays each, so keeping even a tenth of each
    # bake's memory over 150+ bakes would exceed 4 MiB at the end. The peak may sit higher
    # while the allocator holds a large bake's freed arrays (1,000 bakes measured: +6.3 MiB
    # peak, -1.3 MiB at the end).
    end_growth = stats["rss_end"] - stats["rss_warm"]
    peak_growth = stats["rss_max"] - stats["rss_warm"]
    assert end_growth < 4 * 2**20, f"RSS grew {end_growth / 2**20:.1f} MiB after warm-up"
    assert peak_growth < 24 * 2**20, f"RSS peaked {peak_growth / 2**20:.1f} MiB above warm-up"


def test_bake_many_volumes_no_growth(ctx):
    """200 mixed bakes in CI (the stress run does 1,000)."""
    n = 200
    stats = bake_many(ctx, n, warmup=50)
    print(f"200 bakes: RSS warm {stats['rss_warm'] / 2**20:.1f} MiB, peak {stats['rss_max'] / 2**20:.1f}, "
          f"end {stats['rss_end'] / 2**20:.1f}")
    check_flat(stats, n)


@pytest.mark.stress
def test_bake_1000_volumes_no_growth(ctx, capsys):
    n = 1000
    stats = bake_many(ctx, n, warmup=100)
    with capsys.disabled():
        print(f"\n1000 bakes: GL objects made {stats['made']}, live 0; RSS after warm-up "
              f"{stats['rss_warm'] / 2**20:.1f} MiB, max after {stats['rss_max'] / 2**20:.1f} MiB, "
              f"end {stats['rss_end'] / 2**20:.1f} MiB; programs {stats['programs_end']}")
    check_flat(stats, n)


def test_failed_bake_releases_its_objects(ctx, monkeypatch):
    """A stage that raises half-way still releases what the earlier stages made."""
    bake_module = sys.modules["aogpu.bake"]  # the package attribute aogpu.bake is the function

    # Arrays, not a prepared Mesh: the bake uploads them itself (a Mesh's upload is kept).
    mesh = aogpu.load_mesh(mesh_path("spot"))
    mesh = (mesh.vertices, mesh.faces)
    aogpu.bake(mesh, 8, context=ctx)  # warm the programs
    log = GLObjectLog(ctx.gl)

    def broken(*args, **kw):
        raise RuntimeError("simulated failure in the encode stage")

    monkeypatch.setattr(bake_module, "encode_to_buffer", broken)  # the bake's encode stage
    try:
        with pytest.raises(RuntimeError, match="simulated"):
            aogpu.bake(mesh, 8, context=ctx)
        assert len(log.objects) >= 5 and not log.live()
    finally:
        log.restore()


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


def check_contexts_cycle(n: int) -> dict:
    mesh = aogpu.load_mesh(mesh_path("spot"))
    for _ in range(5):  # warm-up: driver caches, shader disk cache
        with aogpu.Context() as c:
            aogpu.bake(mesh, 8, context=c)
    before = dict(rss=rss_bytes(), fds=_open_fds(), threads=_threads())
    for _ in range(n):
        with aogpu.Context() as c:
            aogpu.bake(mesh, 8, context=c)
    after = dict(rss=rss_bytes(), fds=_open_fds(), threads=_threads())
    assert after["fds"] <= before["fds"], (before, after)
    assert after["threads"] <= before["threads"], (before, after)
    # A leaked context costs megabytes (llvmpipe state, its compiled shaders): 50 of them
    # would be far beyond this bound.
    assert after["rss"] - before["rss"] < 16 * 2**20, (before, after)
    return dict(before=before, after=after)


def test_50_contexts_leak_nothing():
    check_contexts_cycle(50)


def test_two_contexts_do_not_interfere():
    """Interleaved bakes on two contexts give bit-identical volumes, and releasing one leaves
    the other working (before make_current, it then silently produced zeros)."""
    mesh = aogpu.load_mesh(mesh_path("spot"))
    a = aogpu.Context()
    expected = aogpu.bake(mesh, 16, context=a, keep_octants=True)
    b = aogpu.Context()
    for _ in range(3):
        va = aogpu.bake(mesh, 16, context=a, keep_octants=True)
        vb = aogpu.bake(mesh, (16, 16, 16), context=b, keep_octants=True)
        assert np.array_equal(va.data, expected.data) and np.array_equal(vb.data, expected.data)
    # Programs live in their own context: B compiled its own, not A's.
    assert set(a._programs) == set(b._programs)
    b.release()
    after = aogpu.bake(mesh, 16, context=a, keep_octants=True)
    assert np.array_equal(after.data, expected.data)
    with pytest.raises(aogpu.ContextError, match="released"):
        aogpu.bake(mesh, 16, context=b)
    a.release()


NO_GL_SCRIPT = textwrap.dedent("""
    import ctypes.util, sys
    import numpy as np
    ctypes.util.find_library = lambda name: None          # hide libOSMesa
    import aogpu.gl.osmesa
    aogpu.gl.osmesa._LIBRARY_NAMES = ("libOSMesa-not-installed.so",)
    import aogpu, aogpu.reference
    v = np.array([[0.0, 0, 0], [1, 0, 0.2], [0, 1, 0.1]])
    vol = aogpu.reference.bake((v, np.array([[0, 1, 2]])), 8)
    assert np.isfinite(vol.data).all() and vol.W.max() > 0
    print("reference ok")
    for call in (lambda: aogpu.Context(), lambda: aogpu.bake((v, np.array([[0, 1, 2]])), 8)):
        try:
            call()
        except aogpu.ContextError as exc:
            print("ContextError:", exc)
        else:
            sys.exit("a GPU call worked without GL")
""")


def test_without_gl_the_reference_path_works():
    """With EGL pointed at no vendor library and OSMesa hidden, aogpu imports, the reference
    bake works, and only GPU calls raise ContextError."""
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl_vendor.json",
               PYTHONPATH=str(REPO))
    env.pop("AOGPU_BACKEND", None)
    proc = subprocess.run([sys.executable, "-c", NO_GL_SCRIPT], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "reference ok"
    assert len(lines) == 3 and all(line.startswith("ContextError: no OpenGL 4.3") for line in lines[1:])
    assert "egl:" in lines[1] and "osmesa:" in lines[1]


def test_gl_errors_in_a_stage_raise_and_release(ctx, monkeypatch):
    """A GL error during a stage (here the stale-framebuffer rebind that every second bake
    used to trigger in the voxeliser) raises GPUError, and the bake still releases its objects."""
    bake_module = sys.modules["aogpu.bake"]
    real_encode = bake_module.encode_to_buffer  # the bake's encode stage

    def encode_with_gl_error(c, grid, swept):
        stale = c.gl.empty_framebuffer((4, 4))
        stale.use()
        stale.release()
        c.gl.empty_framebuffer((4, 4)).release()  # re-binds the deleted one: INVALID_OPERATION
        return real_encode(c, grid, swept)

    mesh = aogpu.load_mesh(mesh_path("spot"))
    aogpu.bake(mesh, 8, context=ctx)
    monkeypatch.setattr(bake_module, "encode_to_buffer", encode_with_gl_error)
    log = GLObjectLog(ctx.gl)
    try:
        with pytest.raises(aogpu.GPUError, match="GL_INVALID_OPERATION in the encode stage"):
            aogpu.bake(mesh, 8, context=ctx)
        # coverage (2), the two framebuffers above and the encoded texels; the mesh's upload and
        # the sweep's textures are the context's, made by the first bake
        assert len(log.objects) >= 5 and not log.live()
    finally:
        log.restore()
        ctx.unbind_framebuffer()
    monkeypatch.undo()
    for res in (8, 16, (5, 7, 9)):  # consecutive bakes leave no GL error behind
        aogpu.bake(mesh, res, context=ctx)
        assert ctx.gl.error == "GL_NO_ERROR"


@pytest.mark.parametrize("groups", [1, 65535, 65536, 262144, 2048**3 // 64])
def test_dispatch_2d_stays_within_the_group_limit(groups):
    from aogpu.gl.dispatch import dispatch_2d

    x, y, z = dispatch_2d(groups)
    assert max(x, y) <= 65535 and z == 1 and x * y >= groups and x * (y - 1) < groups


def test_a_released_renderer_or_a_stale_framebuffer_does_not_break_the_next_raster_bake(ctx):
    """moderngl binds the last-bound framebuffer again after making a new one. A Renderer
    released while its framebuffer was bound (every render), or a caller's framebuffer released
    while bound, made the next raster voxelisation on the context fail with
    GL_INVALID_OPERATION: a soak found it, in whichever test baked next (random order)."""
    mesh = aogpu.load_mesh(mesh_path("spot"))
    want = aogpu.bake(mesh, 8, context=ctx, voxelize_method="raster")
    with Renderer((8, 8), ctx) as r:
        r.render(Scene([SceneObject(mesh, want)], Camera.orbit((0, 0, 0), 1.0, 30.0, 20.0)))
    assert np.array_equal(aogpu.bake(mesh, 8, context=ctx, voxelize_method="raster").data, want.data)
    ctx.make_current()
    stale = ctx.gl.empty_framebuffer((4, 4))
    stale.use()
    stale.release()
    assert np.array_equal(aogpu.bake(mesh, 8, context=ctx, voxelize_method="raster").data, want.data)
    with Renderer((8, 8), ctx):  # making one is safe too
        pass


def test_cell_group_matches_its_shader_include():
    """The per-cell passes' work-group shape is written twice, in Python and GLSL: the same."""
    text = (shader_root() / "bake" / "cell_group.glsl").read_text()
    found = re.search(r"local_size_x = (\d+), local_size_y = (\d+), local_size_z = (\d+)", text)
    assert found and tuple(int(g) for g in found.groups()) == CELL_GROUP
    assert cell_groups((64, 64, 64)) == (8, 16, 32) and cell_groups((9, 5, 3)) == (2, 2, 2)
