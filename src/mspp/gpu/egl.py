"""EGL and a few GL entry points through :mod:`ctypes`, which lets go of Python's lock for the
length of each call (moderngl keeps it through its own).

Two uses (issue 18): a second thread writing a time series' next step into a texture through
a context shared with the renderer's (:mod:`.staging`), and the renderer's own ``glFlush`` at
each change of render target and ``glMemoryBarrier`` between passes that write images
(:attr:`.executor.Executor.flush`, :attr:`.executor.Executor.barrier`): llvmpipe rasterises
what was drawn when it is flushed or a barrier is met, in the calling thread where
``LP_NUM_THREADS=0``, so done here that work leaves Python's lock to the other thread instead
of holding it inside moderngl's call. And the frame's timer query read in 64 bits
(:class:`TimeQuery`), which moderngl reads in 32, and some layers of a texture read back
(:func:`layer_reader`, sort-last ranks' light layers), which moderngl reads whole.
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
    "eglGetCurrentSurface": (PTR, [INT]),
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


EGL_DRAW, EGL_READ = 0x3059, 0x305A


def current() -> tuple | None:
    """The calling thread's current EGL binding (display, draw and read surfaces, context),
    to give back with :func:`make_current`; None without EGL."""
    try:
        lib = library()
    except GLError:
        return None
    return (
        lib.eglGetCurrentDisplay(),
        lib.eglGetCurrentSurface(EGL_DRAW),
        lib.eglGetCurrentSurface(EGL_READ),
        lib.eglGetCurrentContext(),
    )


def make_current(binding: tuple | None) -> None:
    """Make ``binding`` (from :func:`current`) the calling thread's again. With none current
    then, release whatever is now: a context destroyed while current stays current (and
    drawn into) until another is made so. Quiet where the old context is gone too."""
    if binding is None:
        return
    lib = library()
    display, draw, read, context = binding
    if context:
        if lib.eglMakeCurrent(display, draw, read, context):
            return
    display = lib.eglGetCurrentDisplay()
    if display:
        lib.eglMakeCurrent(display, None, None, None)


GL_ALL_BARRIER_BITS = 0xFFFFFFFF


def _released(name: str, restype, *argtypes) -> Callable | None:
    """The GL function ``name`` through ctypes when the calling thread's current context is
    EGL's (the renderer's standalone one), else None (a window's context, or no EGL)."""
    try:
        if not library().eglGetCurrentContext():
            return None
        return gl_function(name, restype, *argtypes)
    except (GLError, AttributeError):
        return None


def flusher() -> Callable[[], None] | None:
    """``glFlush`` without Python's lock (:func:`_released`), or None."""
    return _released("glFlush", None)


def barrier() -> Callable[[], None] | None:
    """``glMemoryBarrier(GL_ALL_BARRIER_BITS)`` without Python's lock, what moderngl's
    ``Context.memory_barrier()`` calls with it, or None (:func:`_released`). On llvmpipe a
    barrier rasterises everything drawn before it, in the calling thread: fused MSPP's
    barriers between passes are where almost all of its frame's time goes (512^3, 256
    slices: 32 a frame, 104 of 117 ms), which moderngl would spend holding the lock."""
    fn = _released("glMemoryBarrier", None, UINT)
    return None if fn is None else functools.partial(fn, GL_ALL_BARRIER_BITS)


GL_RED, GL_FLOAT = 0x1903, 0x1406


def layer_reader() -> Callable | None:
    """``read(texture, first, count)``: layers ``first..first+count-1`` of a one-channel
    moderngl texture array or 3-D texture as a float32 ``(count, height, width)`` array, by
    ``glGetTextureSubImage`` (GL 4.5) without Python's lock (:func:`_released`); moderngl's
    ``read`` returns every layer. None where the context is not EGL's."""
    fn = _released(
        "glGetTextureSubImage", None, UINT, INT, INT, INT, INT, INT, INT, INT, UINT, UINT, INT, PTR
    )
    if fn is None:
        return None

    def read(texture, first: int, count: int):
        import numpy as np

        w, h = texture.size[:2]
        out = np.empty((count, h, w), np.float32)
        fn(texture.glo, 0, 0, 0, first, w, h, count, GL_RED, GL_FLOAT, out.nbytes, out.ctypes.data)
        return out

    return read


GL_TIME_ELAPSED, GL_QUERY_RESULT = 0x88BF, 0x8866


class TimeQuery:
    """A ``GL_TIME_ELAPSED`` query read in 64 bits, through ctypes (:func:`time_query`):
    moderngl's ``Query.elapsed`` reads the result in 32, so a frame of 2**32 ns (4.3 s) or
    more comes back as 2**32 - 1, which is also what llvmpipe answers a context's first timed
    frame with. Used as moderngl's: ``with query: ...`` then ``query.elapsed`` (ns)."""

    def __init__(self, functions: dict):
        self._fn = functions
        name = UINT()
        functions["glGenQueries"](1, ctypes.byref(name))
        self._name = name

    def __enter__(self) -> TimeQuery:
        self._fn["glBeginQuery"](GL_TIME_ELAPSED, self._name)
        return self

    def __exit__(self, *exc) -> None:
        self._fn["glEndQuery"](GL_TIME_ELAPSED)

    @property
    def elapsed(self) -> int:
        """The last query's nanoseconds (waits for the result)."""
        value = ctypes.c_uint64()
        self._fn["glGetQueryObjectui64v"](self._name, GL_QUERY_RESULT, ctypes.byref(value))
        return int(value.value)

    def release(self) -> None:
        if self._name.value:
            self._fn["glDeleteQueries"](1, ctypes.byref(self._name))
            self._name = UINT()


def time_query() -> TimeQuery | None:
    """A :class:`TimeQuery` in the calling thread's current context when it is EGL's, else
    None (a window's context, or no EGL: moderngl's query then)."""
    names = {
        "glGenQueries": (None, INT, ctypes.POINTER(UINT)),
        "glDeleteQueries": (None, INT, ctypes.POINTER(UINT)),
        "glBeginQuery": (None, UINT, UINT),
        "glEndQuery": (None, UINT),
        "glGetQueryObjectui64v": (None, UINT, UINT, ctypes.POINTER(ctypes.c_uint64)),
    }
    functions = {}
    for name, (restype, *argtypes) in names.items():
        fn = _released(name, restype, *argtypes)
        if fn is None:
            return None
        functions[name] = fn
    return TimeQuery(functions)
