"""OpenGL context creation (headless EGL) and the capability checks mspp relies on.

The EGL device is the driver's first unless ``MSPP_EGL_DEVICE`` names another (its index in
the driver's list, ``eglQueryDevicesEXT``): on a machine with several GPUs, each process (a
Dask worker, ALGORITHMS.md §10) renders on the one it is given.
"""

from __future__ import annotations

import os

import moderngl

from ..errors import GLError, InputError
from .specs import Capabilities

REQUIRED_GL = 430
DEVICE_ENV = "MSPP_EGL_DEVICE"


def egl_device() -> int | None:
    """The EGL device index ``MSPP_EGL_DEVICE`` asks for (None: unset or empty, the driver's
    first).

    Raises
    ------
    InputError
        The variable is not a non-negative integer.
    """
    text = os.environ.get(DEVICE_ENV, "").strip()
    if not text:
        return None
    if not text.isdigit():
        raise InputError(f"{DEVICE_ENV} must be an EGL device index (0, 1, ...), got {text!r}")
    return int(text)


def create_context() -> moderngl.Context:
    """A standalone (offscreen) OpenGL 4.3+ core context through EGL, on the device
    ``MSPP_EGL_DEVICE`` names (:func:`egl_device`).

    Raises
    ------
    GLError
        When no EGL/OpenGL driver is available (the message says which packages provide one)
        or the device asked for is not there.
    """
    device = egl_device()
    chosen = {} if device is None else {"device_index": device}
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=REQUIRED_GL, **chosen)
    except Exception as exc:  # moderngl/glcontext raise bare Exceptions
        if device is not None:  # glcontext: "requested device index 1, but found 1 devices"
            raise GLError(f"{DEVICE_ENV}={device}: no such EGL device ({exc})") from None
        raise GLError(
            f"cannot create an OpenGL {REQUIRED_GL // 100}.{REQUIRED_GL % 100 // 10} context "
            f"through EGL ({exc}); install Mesa's EGL driver "
            "(Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from None
    check_context(ctx)
    from . import egl

    # the EGL binding that makes it current: renderers on it make it so before they use it
    ctx.extra = {"egl": egl.current()}
    return ctx


def egl_binding(ctx: moderngl.Context) -> tuple | None:
    """The EGL binding that makes ``ctx`` current, for a context :func:`create_context` made
    (None for others: a window's, whose toolkit makes it current)."""
    extra = getattr(ctx, "extra", None)
    return extra.get("egl") if isinstance(extra, dict) else None


def check_context(ctx: moderngl.Context) -> None:
    """Raise :class:`GLError` unless ``ctx`` offers what the renderer needs."""
    if ctx.version_code < REQUIRED_GL:
        raise GLError(f"OpenGL {ctx.version_code} is too old; mspp needs {REQUIRED_GL} or newer")


def max_color_attachments(ctx: moderngl.Context) -> int:
    """How many colour targets a framebuffer can have (bounds a pass that writes one per
    slice)."""
    return int(min(ctx.info["GL_MAX_COLOR_ATTACHMENTS"], ctx.info["GL_MAX_DRAW_BUFFERS"]))


def describe(ctx: moderngl.Context) -> str:
    """``renderer / version`` of the context, for statistics and benchmark headers."""
    return f"{ctx.info['GL_RENDERER']} / OpenGL {ctx.info['GL_VERSION']}"


def capabilities(ctx: moderngl.Context) -> Capabilities:
    """What ``ctx`` offers that planning depends on."""
    info = ctx.info
    return Capabilities(
        max_color_attachments=max_color_attachments(ctx),
        max_3d_texture_size=int(info["GL_MAX_3D_TEXTURE_SIZE"]),
        max_texture_size=int(info["GL_MAX_TEXTURE_SIZE"]),
        renderer=describe(ctx),
    )
