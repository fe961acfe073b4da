"""The headless GL context: EGL first, OSMesa as the fallback, GL 4.3 core required."""

from __future__ import annotations

import ctypes
import os
import time
import weakref
from collections import OrderedDict
from typing import Any, Callable, Hashable, Mapping, Optional

import moderngl

from ..errors import ContextError, GridError, ShaderError
from .osmesa import OSMesaLoader
from .shaders import build_source

REQUIRED_GL = 430

#: Resources :meth:`Context.keep` holds at most (a mesh upload is ~68 bytes per triangle),
#: and the bytes they may hold together (the newest is kept even when alone above it).
MAX_KEPT = 4
MAX_KEPT_BYTES = 256 * 2**20
BACKENDS = ("egl", "osmesa")
_PACKAGES = {
    "egl": "libegl1 and libegl-mesa0 (Mesa) or the NVIDIA driver's EGL",
    "osmesa": "libosmesa6 (Mesa)",
}


def _create(backend: str) -> tuple[moderngl.Context, Any]:
    if backend == "egl":
        return moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL), None
    if backend == "osmesa":

        loader = OSMesaLoader()
        try:
            return moderngl.create_context(standalone=True, require=REQUIRED_GL, context=loader), loader
        except Exception:
            loader.release()
            raise
    raise ContextError(f"unknown GL backend {backend!r}; choose one of {', '.join(BACKENDS)}")


#: The backend of the aogpu context this process last made current (GL runs on one thread).
_last_backend: Optional[str] = None


def _egl_unbind() -> None:
    """Tell EGL that none of its contexts is current. OSMesa and Mesa's EGL share one GL
    dispatch (libglapi): after an OSMesa context was current (or destroyed), EGL still
    believes its last context is current, so making that one current again changes nothing
    and every GL call goes nowhere (GL_MAX_3D_TEXTURE_SIZE reads 0, buffers cannot be made;
    measured on Mesa llvmpipe). Unbinding first makes the next eglMakeCurrent a real switch."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    display = egl.eglGetCurrentDisplay()
    if display:
        egl.eglMakeCurrent(display, None, None, None)


def _egl_function(name: str, require_current: bool = False) -> int:
    """``eglGetProcAddress(name)``, or 0 without libEGL (or, with ``require_current``, when
    no EGL context is current: a GLX window's functions are not EGL's to give)."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return 0
    if require_current:
        egl.eglGetCurrentContext.restype = ctypes.c_void_p
        if not egl.eglGetCurrentContext():
            return 0
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    return egl.eglGetProcAddress(name.encode()) or 0


class Context:
    """A standalone moderngl context plus a cache of compiled programs.

    ``backend`` is ``"egl"``, ``"osmesa"`` or ``None`` (then ``$AOGPU_BACKEND``, else EGL
    then OSMesa). Raises :class:`ContextError` naming what was tried when nothing works.
    """

    def __init__(self, backend: Optional[str] = None) -> None:
        choice = backend or os.environ.get("AOGPU_BACKEND") or None
        if choice is not None:
            choice = choice.strip().lower()
            if choice not in BACKENDS:
                raise ContextError(
                    f"unknown GL backend {choice!r} (from "
                    f"{'argument' if backend else 'AOGPU_BACKEND'}); choose one of {', '.join(BACKENDS)}"
                )
        tried = [choice] if choice else list(BACKENDS)
        failures = []
        start = time.perf_counter()
        for name in tried:
            try:
                self.gl, self._loader = _create(name)
            except ContextError:
                raise
            except Exception as exc:
                first = (str(exc).splitlines() or [type(exc).__name__])[0]
                failures.append(f"{name}: {first} (needs {_PACKAGES[name]})")
                continue
            self.backend = name
            break
        else:
            raise ContextError(
                f"no OpenGL {REQUIRED_GL // 100}.{REQUIRED_GL % 100 // 10} context could be created; tried "
                + "; ".join(failures)
            )
        self.creation_seconds = time.perf_counter() - start
        _owned.add(self)
        self.make_current()
        self._default_fbo: Any = None
        self._programs: dict[tuple, Any] = {}
        self._kept: OrderedDict[tuple, tuple[weakref.ref, Any]] = OrderedDict()
        self.compile_seconds: dict[str, float] = {}
        self._functions: dict[str, int] = {}
        self._scratch: dict[str, tuple[Hashable, Any]] = {}

    @classmethod
    def wrap(cls, gl: moderngl.Context) -> "Context":
        """A Context around an existing moderngl context (a window's), which stays its
        owner's: :meth:`release` frees the cached programs but not ``gl`` itself. Raises
        :class:`ContextError` below OpenGL 4.3 (bakes need compute shaders)."""
        if gl.version_code < REQUIRED_GL:
            raise ContextError(
                f"the window's OpenGL context is {gl.version_code // 100}.{gl.version_code % 100 // 10}; "
                f"aogpu needs {REQUIRED_GL // 100}.{REQUIRED_GL % 100 // 10} (ask the window for gl_version=(4, 3))"
            )
        self = cls.__new__(cls)
        self.gl, self._loader, self._owns_gl = gl, None, False
        self._default_fbo = None
        self.backend = "window"
        self.creation_seconds = 0.0
        self._programs = {}
        self._kept = OrderedDict()
        self.compile_seconds = {}
        self._functions = {}
        self._scratch = {}
        return self

    # -- device facts -------------------------------------------------------------------
    @property
    def renderer(self) -> str:
        return str(self.gl.info["GL_RENDERER"])

    @property
    def version(self) -> str:
        return str(self.gl.info["GL_VERSION"])

    @property
    def max_3d_texture_size(self) -> int:
        return int(self.gl.info["GL_MAX_3D_TEXTURE_SIZE"])

    @property
    def max_storage_block_size(self) -> int:
        """GL_MAX_SHADER_STORAGE_BLOCK_SIZE in bytes: the largest buffer one shader block can see."""
        return int(self.gl.info["GL_MAX_SHADER_STORAGE_BLOCK_SIZE"])

    @property
    def is_software(self) -> bool:
        r = self.renderer.lower()
        return "llvmpipe" in r or "softpipe" in r or "swrast" in r

    def limits(self) -> dict[str, Any]:
        """The limits that matter to a bake, by GL name."""
        info = self.gl.info
        keys = [
            "GL_MAX_3D_TEXTURE_SIZE",  # the volume, and 8x the shortest axis for the octant textures
            "GL_MAX_TEXTURE_SIZE",  # rows of the distance stage's metric triangles
            "GL_MAX_COMPUTE_WORK_GROUP_SIZE",
            "GL_MAX_COMPUTE_WORK_GROUP_COUNT",
            "GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS",
            "GL_MAX_COMPUTE_SHARED_MEMORY_SIZE",
            "GL_MAX_SHADER_STORAGE_BLOCK_SIZE",
            "GL_MAX_FRAMEBUFFER_WIDTH",
            "GL_MAX_FRAMEBUFFER_HEIGHT",
        ]
        return {k: info[k] for k in keys if k in info}

    def timer_query(self) -> moderngl.Query:
        """One GL time-elapsed query per context, reused (moderngl queries cannot be released)."""
        if getattr(self, "_timer", None) is None:
            self._timer = self.gl.query(time=True)
        return self._timer

    def make_current(self) -> None:
        """Make this GL context the thread's current one.

        GL calls go to whichever context is current, not to the one a moderngl object came
        from: with two contexts in a process, work on one while the other is current lands in
        the wrong context, and releasing a context leaves none current (later calls then
        silently do nothing; both measured on EGL/llvmpipe). Every aogpu entry point that
        touches the GPU calls this first.
        """
        global _last_backend
        if self.released:
            raise ContextError("this aogpu.Context was released; create a new one")
        if _last_backend == "osmesa" and self.backend != "osmesa":
            _egl_unbind()
        self.gl.__enter__()
        _last_backend = self.backend

    def gl_function(self, name: str) -> int:
        """The address of GL entry point ``name`` for this context (0 when it can't be found):
        for what moderngl does not wrap, such as ``glClearTexImage``. EGL's and OSMesa's
        lookups; a window's context (GLX, or EGL under Wayland) tries EGL's, else gives 0."""
        if name not in self._functions:
            address = 0
            if self._loader is not None:
                address = self._loader.load_opengl_function(name)
            elif self.backend in ("egl", "window"):
                address = _egl_function(name, require_current=self.backend == "window")
            self._functions[name] = address
        return self._functions[name]

    def unbind_framebuffer(self) -> None:
        """Bind framebuffer 0. Call before releasing a framebuffer that is bound: moderngl
        remembers the bound one and re-binds it after creating the next framebuffer, which
        for a deleted one is GL_INVALID_OPERATION."""
        if self._default_fbo is None:
            self._default_fbo = self.gl.detect_framebuffer(0)
        self._default_fbo.use()

    @property
    def released(self) -> bool:
        return isinstance(self.gl.mglo, moderngl.InvalidObject)

    # -- programs -------------------------------------------------------------------------
    def compute(self, name: str, defines: Optional[Mapping[str, object]] = None) -> moderngl.ComputeShader:
        """A compiled compute shader from ``shaders/NAME``, cached per defines."""
        key = ("compute", name, tuple(sorted((defines or {}).items())))
        self.make_current()
        if key not in self._programs:
            source = build_source(name, defines)
            self._programs[key] = self._compile(name, lambda: self.gl.compute_shader(source))
        return self._programs[key]

    def program(self, vertex: str, fragment: str, geometry: Optional[str] = None,
                defines: Optional[Mapping[str, object]] = None) -> moderngl.Program:
        """A compiled render program from ``shaders/`` stage files, cached per defines."""
        key = ("program", vertex, fragment, geometry, tuple(sorted((defines or {}).items())))
        self.make_current()
        if key not in self._programs:
            sources = dict(
                vertex_shader=build_source(vertex, defines),
                fragment_shader=build_source(fragment, defines),
            )
            if geometry:
                sources["geometry_shader"] = build_source(geometry, defines)
            self._programs[key] = self._compile(fragment, lambda: self.gl.program(**sources))
        return self._programs[key]

    # -- resources kept between calls ------------------------------------------------------
    def scratch(self, role: str, key: Hashable, make: Callable[[], Any]) -> Any:
        """Working memory for one ``role`` (say, the sweep's seed texture), reused by the next
        call with the same ``key`` (its size and type) and replaced by one with another: at
        most one resource a role, freed by :meth:`release`. llvmpipe zero-fills every new
        texture, which cost as much as the sweep itself at 64^3 (4 ms for 8 MiB, bunny). The
        contents are the last user's: callers clear what they need cleared and must not
        release it themselves."""
        self.make_current()
        entry = self._scratch.get(role)
        if entry is not None and entry[0] == key:
            return entry[1]
        if entry is not None:
            entry[1].release()
            del self._scratch[role]
        resource = make()
        self._scratch[role] = (key, resource)
        return resource

    def keep(self, owner: Any, key: Hashable, make: Callable[[], Any]) -> Any:
        """The resource ``make()`` built for ``owner`` and ``key``, built once and kept.

        It stays on this context while ``owner`` (any object that takes weak references,
        e.g. a prepared :class:`aogpu.Mesh`) lives, until newer ones push it out
        (:data:`MAX_KEPT`, :data:`MAX_KEPT_BYTES` by the resources' ``nbytes``), or until
        :meth:`release`. The resource needs a ``release()``; callers must not
        release it themselves.
        """
        self.make_current()
        full_key = (id(owner), key)
        entry = self._kept.get(full_key)
        if entry is not None and entry[0]() is owner:
            self._kept.move_to_end(full_key)
            return entry[1]
        resource = make()
        if entry is not None:  # a dead owner's id was reused
            entry[1].release()
        self._kept[full_key] = (weakref.ref(owner), resource)
        for k in [k for k, (ref, _) in self._kept.items() if ref() is None]:
            self._kept.pop(k)[1].release()
        while len(self._kept) > MAX_KEPT or (len(self._kept) > 1 and self._kept_bytes() > MAX_KEPT_BYTES):
            self._kept.popitem(last=False)[1][1].release()
        return resource

    def _kept_bytes(self) -> int:
        return sum(getattr(resource, "nbytes", 0) for _, resource in self._kept.values())

    def _compile(self, name: str, make):
        start = time.perf_counter()
        try:
            self.make_current()
            prog = make()
        except Exception as exc:
            raise ShaderError(f"GLSL compile/link of {name} failed: {exc}") from None
        self.compile_seconds[name] = self.compile_seconds.get(name, 0.0) + time.perf_counter() - start
        return prog

    def release(self) -> None:
        """Release every program and the context itself."""
        if self.released:
            return
        self.make_current()  # delete the programs in this context, not in whichever is current
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
        for _, resource in self._kept.values():
            resource.release()
        self._kept.clear()
        for _, resource in self._scratch.values():
            resource.release()
        self._scratch.clear()
        if getattr(self, "_owns_gl", True):
            self.gl.release()
        if self._loader is not None:
            self._loader.release()
            self._loader = None

    def __enter__(self) -> "Context":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


_default: Optional[Context] = None
# Contexts made by Context() (not wrap()), so the CLI can release the ones its command made
# however it ends, Ctrl-C and SIGTERM included.
_owned: "weakref.WeakSet[Context]" = weakref.WeakSet()


def owned_contexts() -> list[Context]:
    """The contexts made by ``Context()`` in this process that are alive and not released."""
    return [c for c in list(_owned) if not c.released]


def device_choice(ctx: Context, explicit: Optional[str], env_var: str, on_cpu: str, on_gpu: str,
                  choices: tuple, what: str) -> str:
    """A per-device layout: ``explicit``, else ``$env_var``, else ``on_cpu`` on CPU devices
    (llvmpipe) and ``on_gpu`` on GPUs. Raises :class:`GridError` naming ``what`` when the
    choice is not one of ``choices``."""
    chosen = explicit or os.environ.get(env_var) or (on_cpu if ctx.is_software else on_gpu)
    if chosen not in choices:
        raise GridError(f"unknown {what} {chosen!r}; choose one of {', '.join(choices)}")
    return chosen


def default_context() -> Context:
    """The process-wide context that ``aogpu.bake`` uses when none is given (a new one if the
    last was released: a cached released context would fail every later default bake)."""
    global _default
    if _default is None or _default.released:
        _default = Context()
    return _default
