"""EGL and a few GL entry points through :mod:`ctypes`, which lets go of Python's lock for the
length of each call (moderngl keeps it through its own).

Two uses (issue 18): a second thread writing a time series' next step into a texture through
a context shared with the renderer's (:mod:`.staging`), and the renderer's own ``glFlush`` at
each change of render target (:attr:`.executor.Executor.flush`): llvmpipe rasterises what was
drawn when it is flushed, in the calling thread where ``LP_NUM_THREADS=0``, so done here that
work leaves Python's lock to the other thread instead of holding it inside moderngl's next
call.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from collections.abc import Callable

from ..errors import GLError

PTR, INT, UINT = ctypes.c_void_p, ctypes.c_int, ctypes.c_uint
_FUNCTIONS = {
    "eglGetCurrentDisplay": (PTR, []),
    "eglGetCurrentContext": (PTR, []),
    "eglQueryContext": (UINT, [PTR, PTR, INT, ctypes.POINTER(INT)]),
    "eglChooseConfig": (
        UINT,
        [PTR, ctypes.POINTER(INT), ctypes.POINTER(PTR), INT, ctypes.POINTER(INT)],
    ),
    "eglCreateContext": (PTR, [PTR, PTR, PTR, ctypes.POINTER(INT)]),
    "eglDestroyContext": (UINT, [PTR, PTR]),
    "eglMakeCurrent": (UINT, [PTR, PTR, PTR, PTR]),
    "eglBindAPI": (UINT, [UINT]),
    "eglGetError": (INT, []),
    "eglGetProcAddress": (PTR, [ctypes.c_char_p]),
}


@functools.cache
def library() -> ctypes.CDLL:
    """libEGL, its functions typed.

    Raises
    ------
    GLError
        There is no libEGL.
    """
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        raise GLError(f"cannot load EGL ({exc})") from None
    for fn, (res, args) in _FUNCTIONS.items():
        f = getattr(lib, fn)
        f.restype, f.argtypes = res, args
    return lib


def gl_function(name: str, restype, *argtypes) -> Callable:
    """The GL function ``name`` (EGL's ``eglGetProcAddress``: any context's, dispatched to
    the calling thread's current one), called without Python's lock.

    Raises
    ------
    GLError
        EGL does not know it.
    """
    address = library().eglGetProcAddress(name.encode())
    if not address:
        raise GLError(f"{name} not found through eglGetProcAddress")
    return ctypes.CFUNCTYPE(restype, *argtypes)(address)


def flusher() -> Callable[[], None] | None:
    """``glFlush`` through ctypes when the calling thread's current context is EGL's (the
    renderer's standalone one), else None (a window's context, or no EGL)."""
    try:
        if not library().eglGetCurrentContext():
            return None
        return gl_function("glFlush", None)
    except (GLError, AttributeError):
        return None
