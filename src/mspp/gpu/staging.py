"""A time series' next step written into a spare 3-D texture by a background thread (issue 18).

While the renderer draws step k on its own thread, the series' reader (:meth:`mspp.series.
Series.playing`) writes step k+1 into a second volume texture through an EGL context shared
with the renderer's, and puts a fence after it there (``glFenceSync``); the renderer then
takes that texture in place of its own (:meth:`TextureStager.take`: its context waits for the
fence, ``glWaitSync``) and hands the one it drew with back as the next spare, with a fence
after its last frame that the reader's context waits for before writing it again. The step is
written in pieces of a few z planes (:attr:`TextureStager.CHUNK_BYTES`): Mesa locks the
textures shared between the contexts for the length of each write, and the renderer's draws
wait for that lock. The GL calls here go through :mod:`ctypes`, which lets go of Python's lock
for the length of each call: moderngl keeps it through its own, so its ``Texture3D.write`` in a
second thread would wait for the renderer instead of overlapping it.

glcontext's ``share`` mode needs a current surface, which a standalone (surfaceless) context
has not, so the shared context is made here with EGL directly: the renderer's display and
config (``eglQueryContext``'s ``EGL_CONFIG_ID``), the renderer's context as the one to share
with, made current surfaceless (``EGL_KHR_surfaceless_context``, as glcontext makes its own)
for the length of each write, in whichever thread writes.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import GLError
from ..scene import Volume
from .context import egl_binding
from .egl import INT, PTR, UINT, gl_function, library
from .specs import TextureSpec
from .upload import VolumeUpload, plan_upload

__all__ = ["TextureStager"]

_EGL_NONE = 0x3038
_EGL_CONFIG_ID = 0x3028
_EGL_OPENGL_API = 0x30A2
_CONTEXT_ATTRIBS = (0x3098, 4, 0x30FB, 3, 0x30FD, 1)  # major 4, minor 3, core profile
_GL_TEXTURE_3D = 0x806F
_GL_UNPACK_ALIGNMENT = 0x0CF5
_FORMATS = {1: 0x1903, 2: 0x8227}  # GL_RED, GL_RG
_TYPES = {"f1": 0x1401, "nu2": 0x1403, "f4": 0x1406}  # unsigned byte, unsigned short, float
_GL_SYNC_GPU_COMMANDS_COMPLETE = 0x9117
_GL_TIMEOUT_IGNORED = 0xFFFFFFFFFFFFFFFF
_GL_FUNCTIONS = {
    "glBindTexture": (None, [UINT, UINT]),
    "glPixelStorei": (None, [UINT, INT]),
    "glTexSubImage3D": (None, [UINT, INT, INT, INT, INT, INT, INT, INT, UINT, UINT, PTR]),
    "glFenceSync": (PTR, [UINT, UINT]),
    "glWaitSync": (None, [PTR, UINT, ctypes.c_uint64]),
    "glDeleteSync": (None, [PTR]),
    "glFlush": (None, []),
    "glGetError": (UINT, []),
}


@dataclass
class _Staged:
    data: np.ndarray  # the step's array (the volume the renderer is then given holds it)
    upload: VolumeUpload  # its texture format and value map (array dropped)
    texture: object  # the spare texture, now holding the step
    spec: TextureSpec  # what the renderer made it as
    cache: dict  # planning's, computed ahead for the step (VolumeInfo.cache)
    fence: int | None = None  # after the write, in the writer's context (glFenceSync)


class TextureStager:
    """A spare volume texture and an EGL context shared with ``ctx``'s that writes into it.

    Made on the renderer's thread (``ctx`` current); :meth:`stage` runs on one other thread at
    a time, :meth:`offer`, :meth:`take`, :meth:`stop` and :meth:`release` on the renderer's.

    Raises
    ------
    GLError
        ``ctx`` is not current through EGL (a window's context), or EGL refuses a shared one.
    """

    WAIT = 2.0
    """Seconds :meth:`stage` waits for a spare (a player that stops drawing does not hold
    the reader for longer)."""

    CHUNK_BYTES = 2**21
    """The most bytes one ``glTexSubImage3D`` writes (whole z planes, at least one): Mesa
    holds the textures' lock shared between contexts for the length of a texture write, and
    the renderer's next draw waits for it (in moderngl, holding Python's lock too). Written
    in one call a 512^3 uint8 step held the renderer's frame 18 ms in one draw; in pieces of
    2 MiB a draw waits for one piece at most."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        egl = self._egl = library()
        binding = egl_binding(ctx)  # the renderer's context, whichever is current
        self._display, share = (binding[0], binding[3]) if binding else (None, None)
        if not self._display or not share:
            raise GLError("staging uploads needs an EGL context that mspp made")
        config_id, config, found = INT(), PTR(), INT()
        attribs = (INT * 3)(_EGL_CONFIG_ID, 0, _EGL_NONE)
        if egl.eglQueryContext(self._display, share, _EGL_CONFIG_ID, ctypes.byref(config_id)):
            attribs[1] = config_id.value
        ok = egl.eglChooseConfig(self._display, attribs, ctypes.byref(config), 1, found)
        if not ok or found.value < 1:
            raise GLError(f"eglChooseConfig failed (0x{egl.eglGetError():x})")
        egl.eglBindAPI(_EGL_OPENGL_API)
        cattribs = (INT * 7)(*_CONTEXT_ATTRIBS, _EGL_NONE)
        self._context = egl.eglCreateContext(self._display, config, share, cattribs)
        if not self._context:
            raise GLError(f"cannot create a shared EGL context (0x{egl.eglGetError():x})")
        self._gl = {fn: gl_function(fn, res, *args) for fn, (res, args) in _GL_FUNCTIONS.items()}
        self._lock = threading.Lock()
        self._writing = threading.Lock()  # held while the shared context is current
        self._free = threading.Condition(self._lock)
        # (texture, spec, fence after the frames drawn with it, or None)
        self._spare: tuple[object, TextureSpec, int | None] | None = None
        self._staged: _Staged | None = None
        self._stopped = self._declined = False
        self.active = False  # between start() and stop(): the renderer offers spares
        # prepare(volume, upload) -> planning's cache for the step, on the writer's thread
        self.prepare: Callable[[Volume, VolumeUpload], dict] | None = None
        self.staged_steps = 0  # steps written here (tests, the benchmark)
        self.taken_steps = 0  # steps the renderer drew from a staged texture
        self.takes = 0  # the renderer's frames that looked for a staged texture (take)

    # -- the renderer's thread -------------------------------------------------------------

    def start(self) -> None:
        """Playback begins: the renderer offers a spare texture at its next frame."""
        with self._lock:
            self._stopped, self._declined, self.active = False, False, True

    @property
    def wants_spare(self) -> bool:
        return self.active and self._spare is None and self._staged is None

    def decline(self) -> None:
        """The volume drawn is not one texture (bricked, downsampled, lazy): :meth:`stage`
        gives up instead of waiting for a spare, until the next :meth:`start`."""
        with self._free:
            self._declined = True
            self._free.notify_all()

    def staged_for(self, data: np.ndarray) -> _Staged | None:
        """What was staged with ``data`` (None: nothing is), before :meth:`take`."""
        with self._lock:
            staged = self._staged
            return staged if staged is not None and staged.data is data else None

    def offer(self, texture, spec: TextureSpec, drawn: bool = False) -> None:
        """``texture`` (of ``spec``) is the spare the next :meth:`stage` writes into; ``drawn``:
        the caller's frames drew with it, and a fence put after them in the caller's context
        (current) has the writer's context wait for them before it writes."""
        fence = self._fence() if drawn else None
        with self._free:
            self._spare = (texture, spec, fence)
            self._free.notify_all()

    def take(self, data: np.ndarray) -> _Staged | None:
        """The staged texture when it holds ``data`` (it is then the caller's), else None (a
        texture staged with other data becomes the spare again)."""
        with self._free:
            staged, self._staged = self._staged, None
            self.takes += 1
            self._free.notify_all()  # a stage() waiting for this frame
            if staged is None:
                return None
            if staged.data is data:
                self.taken_steps += 1
                self._wait(staged.fence)  # the caller's context waits for the write
                staged.fence = None
                return staged
            self._spare = (staged.texture, staged.spec, staged.fence)
            self._free.notify_all()
            return None

    def stop(self) -> None:
        """Playback ends: a :meth:`stage` waiting for a spare gives up."""
        with self._free:
            self._stopped, self.active = True, False
            self._free.notify_all()

    def release(self) -> None:
        """Release the textures held here (after :meth:`stop`, the writer finished)."""
        with self._lock:
            held = [s[:3:2] for s in (self._spare,) if s]
            held += [(s.texture, s.fence) for s in (self._staged,) if s]
            self._spare = self._staged = None
        for texture, fence in held:
            self._delete(fence)
            texture.release()

    def close(self) -> None:
        """:meth:`release`, and destroy the shared context."""
        self.stop()
        self.release()
        with self._writing:
            if self._context:
                self._egl.eglDestroyContext(self._display, self._context)
                self._context = None

    # -- the writer's thread ---------------------------------------------------------------

    def stage(self, volume: Volume, after: int | None = None) -> bool:
        """Write ``volume`` into the spare texture (waiting for the renderer to offer one, at
        most :attr:`WAIT` seconds) and finish it; False when it is not (not an in-memory array
        of the spare's size and format, playback stopped or declined, no spare in time: the
        renderer then uploads the step itself). With ``after`` (:attr:`takes` when the step
        before was asked for), not before the renderer's frame of the step before has looked
        for its own (a spare left free by a jump is not written with the next step before that
        frame, which would find the next step there instead of its own and give it back)."""
        data = volume.data
        if not isinstance(data, np.ndarray) or data.ndim != 3 or self._context is None:
            return False
        upload = plan_upload(volume)  # NumPy: lets go of the GIL in its loops
        if upload.dtype not in _TYPES or upload.components not in _FORMATS:
            return False
        array = np.ascontiguousarray(upload.array)
        cache = self.prepare(volume, upload) if self.prepare is not None else {}
        with self._free:
            self._free.wait_for(
                lambda: (
                    (self._spare is not None and (after is None or self.takes > after))
                    or self._stopped
                    or self._declined
                ),
                self.WAIT,
            )
            if self._stopped or self._declined or self._spare is None:
                return False
            if after is not None and self.takes <= after:
                return False
            texture, spec, fence = self._spare
            if spec.size != tuple(reversed(data.shape)) or (spec.components, spec.dtype) != (
                upload.components,
                upload.dtype,
            ):
                return False  # another volume than the one drawn: left to the renderer
            self._spare = None
        try:
            with self._writing:
                if self._context is None:
                    return False  # closed meanwhile
                written = self._write(texture.glo, array, upload, fence)
        except GLError:
            with self._free:
                self._spare = (texture, spec, None)
            raise
        with self._free:
            if self._staged is not None and self._spare is None:  # not drawn: the next spare
                old = self._staged
                self._spare = (old.texture, old.spec, old.fence)
            self._staged = _Staged(data, replace(upload, array=None), texture, spec, cache, written)
            self.staged_steps += 1
        return True

    def _fence(self) -> int:
        """A fence after what the current context was given so far, flushed (another context
        can wait for it only then)."""
        fence = self._gl["glFenceSync"](_GL_SYNC_GPU_COMMANDS_COMPLETE, 0)
        self._gl["glFlush"]()
        return fence

    def _wait(self, fence: int | None) -> None:
        """The current context's next commands wait for ``fence`` (``glWaitSync``: the GPU
        waits, not the calling thread), which is then deleted."""
        if fence:
            self._gl["glWaitSync"](fence, 0, _GL_TIMEOUT_IGNORED)
            self._gl["glDeleteSync"](fence)

    def _delete(self, fence: int | None) -> None:
        if fence:
            self._gl["glDeleteSync"](fence)

    def _write(
        self, name: int, array: np.ndarray, upload: VolumeUpload, after: int | None = None
    ) -> int:
        """Write ``array`` into texture ``name`` through the shared context, once ``after``
        (the fence after the renderer's frames that drew with it) is passed; the fence after
        the write."""
        egl, gl = self._egl, self._gl
        egl.eglBindAPI(_EGL_OPENGL_API)  # per thread
        if not egl.eglMakeCurrent(self._display, None, None, self._context):
            raise GLError(f"eglMakeCurrent failed (0x{egl.eglGetError():x})")
        try:
            self._wait(after)
            depth, height, width = array.shape[:3]
            plane = array[0].nbytes
            step = max(1, self.CHUNK_BYTES // max(plane, 1))  # z planes a call
            gl["glBindTexture"](_GL_TEXTURE_3D, name)
            gl["glPixelStorei"](_GL_UNPACK_ALIGNMENT, 1)
            fmt, kind = _FORMATS[upload.components], _TYPES[upload.dtype]
            for z in range(0, depth, step):
                count = min(step, depth - z)
                pixels = array.ctypes.data + z * plane
                gl["glTexSubImage3D"](
                    _GL_TEXTURE_3D, 0, 0, 0, z, width, height, count, fmt, kind, pixels
                )
            gl["glBindTexture"](_GL_TEXTURE_3D, 0)
            fence = self._fence()  # the renderer's context waits for it before drawing
            error = gl["glGetError"]()
        finally:
            egl.eglMakeCurrent(self._display, None, None, None)
        if error:
            self._delete(fence)
            raise GLError(f"writing a staged volume texture failed (GL error 0x{error:x})")
        return fence
