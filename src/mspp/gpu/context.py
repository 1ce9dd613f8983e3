"""OpenGL context creation (headless EGL) and the capability checks mspp relies on."""

from __future__ import annotations

import moderngl

from ..errors import GLError
from .specs import Capabilities

REQUIRED_GL = 430


def create_context() -> moderngl.Context:
    """A standalone (offscreen) OpenGL 4.3+ core context through EGL.

    Raises
    ------
    GLError
        When no EGL/OpenGL driver is available; the message says which packages provide one.
    """
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # moderngl/glcontext raise bare Exceptions
        raise GLError(
            f"cannot create an OpenGL {REQUIRED_GL // 100}.{REQUIRED_GL % 100 // 10} context "
            f"through EGL ({exc}); install Mesa's EGL driver "
            "(Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from None
    check_context(ctx)
    return ctx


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
