"""A minimal OSMesa loader for moderngl (glcontext has no OSMesa backend).

moderngl accepts any object with ``load_opengl_function(name) -> int`` and ``release()``
as ``context=``; this one creates an offscreen OSMesa core-profile context through ctypes.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_OSMESA_FORMAT = 0x22
_OSMESA_RGBA = 0x1908
_OSMESA_DEPTH_BITS = 0x30
_OSMESA_PROFILE = 0x33
_OSMESA_CORE_PROFILE = 0x34
_OSMESA_CONTEXT_MAJOR_VERSION = 0x36
_OSMESA_CONTEXT_MINOR_VERSION = 0x37
_GL_UNSIGNED_BYTE = 0x1401

_LIBRARY_NAMES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def _open_library() -> ctypes.CDLL:
    names = list(_LIBRARY_NAMES)
    found = ctypes.util.find_library("OSMesa")
    if found:
        names.insert(0, found)
    errors = []
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError as exc:
            errors.append(str(exc))
    raise OSError("; ".join(errors))


class OSMesaLoader:
    """Owns one OSMesa context made current on a 1x1 buffer (we render to our own FBOs)."""

    def __init__(self, major: int = 4, minor: int = 5) -> None:
        lib = _open_library()
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint,
                                          ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        lib.OSMesaGetCurrentContext.restype = ctypes.c_void_p
        attribs = (ctypes.c_int * 11)(
            _OSMESA_FORMAT, _OSMESA_RGBA, _OSMESA_DEPTH_BITS, 24,
            _OSMESA_PROFILE, _OSMESA_CORE_PROFILE,
            _OSMESA_CONTEXT_MAJOR_VERSION, major, _OSMESA_CONTEXT_MINOR_VERSION, minor, 0,
        )
        self._lib = lib
        self._ctx = lib.OSMesaCreateContextAttribs(attribs, None)
        if not self._ctx:
            raise OSError(f"OSMesaCreateContextAttribs failed for a GL {major}.{minor} core context")
        self._buffer = (ctypes.c_ubyte * 4)()
        if not lib.OSMesaMakeCurrent(self._ctx, self._buffer, _GL_UNSIGNED_BYTE, 1, 1):
            lib.OSMesaDestroyContext(self._ctx)
            self._ctx = None
            raise OSError("OSMesaMakeCurrent failed")

    def __enter__(self) -> "OSMesaLoader":
        """Make this context current (moderngl's ``Context.__enter__`` calls this)."""
        if self._ctx and not self._lib.OSMesaMakeCurrent(self._ctx, self._buffer, _GL_UNSIGNED_BYTE, 1, 1):
            raise OSError("OSMesaMakeCurrent failed")
        return self

    def __exit__(self, *exc) -> None:
        # aogpu never nests contexts, so there is no previous one to restore.
        pass

    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode()) or 0

    def release(self) -> None:
        if self._ctx:
            self._lib.OSMesaDestroyContext(self._ctx)
            self._ctx = None
