"""GPU resources and capabilities described by value: plain data, no GL.

A :class:`TextureSpec` says what a texture (or renderbuffer) is: kind, size, components,
format, filtering; a :class:`FramebufferSpec` names the roles attached to a framebuffer;
:class:`Capabilities` says what a context offers. Frame plans are made of these, so planning
needs no context (:class:`~mspp.gpu.resources.ResourcePool` turns them into GL objects).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# bytes per component of a moderngl dtype
_ITEMSIZE = {"f1": 1, "u1": 1, "i1": 1, "f2": 2, "nu2": 2, "u2": 2, "i2": 2, "f4": 4, "u4": 4}

KINDS = ("texture", "array", "volume", "depth", "renderbuffer", "depth_renderbuffer")


@dataclass(frozen=True)
class TextureSpec:
    """A texture or renderbuffer, by value.

    Attributes
    ----------
    kind : str
        ``texture`` (2-D), ``array`` (2-D array of ``layers``), ``volume`` (3-D), ``depth``
        (a depth texture), ``renderbuffer``, ``depth_renderbuffer``.
    size : tuple of int
        ``(w, h)``, or ``(w, h, d)`` for a volume.
    components : int
    dtype : str
        A moderngl dtype (``f1``, ``nu2``, ``f2``, ``f4``...).
    layers : int
        Layers of an ``array``.
    linear : bool
        Bilinear / trilinear filtering (else nearest); edges always clamp.
    target : bool
        A render target (counted in :meth:`ResourcePool.resident_bytes`); data textures
        (the volume, the transfer function) are not.
    """

    kind: str
    size: tuple[int, ...]
    components: int = 1
    dtype: str = "f4"
    layers: int = 1
    linear: bool = False
    target: bool = True

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown texture kind {self.kind!r}")

    @property
    def nbytes(self) -> int:
        """Bytes the resource occupies (as the format says; drivers may pad)."""
        if self.kind in ("depth", "depth_renderbuffer"):
            per = 4
        else:
            per = self.components * _ITEMSIZE[self.dtype]
        return int(math.prod(self.size)) * self.layers * per


@dataclass(frozen=True)
class FramebufferSpec:
    """A framebuffer: the roles of its colour attachments (in order) and of its depth."""

    color: tuple[str, ...]
    depth: str | None = None
    depth_mask: bool = True


@dataclass(frozen=True)
class Capabilities:
    """What a GL context offers that planning depends on (:func:`mspp.gpu.context.capabilities`
    reads them off a context; the defaults are the OpenGL 4.3 minimums mspp relies on, with
    llvmpipe's 3-D texture size)."""

    max_color_attachments: int = 8
    max_3d_texture_size: int = 2048
    max_texture_size: int = 16384
    renderer: str = "unknown"
