"""GPU resources created on demand from their specs, cached by role, released in one place.

A frame plan declares the specs it needs by role (:mod:`mspp.gpu.specs`); :class:`ResourcePool`
keeps one GL object per (role, spec): a role whose spec changes gets a new object, and
:meth:`ResourcePool.retain` releases every one that the frames to keep no longer declare
(framebuffers first, then their attachments). Getting a resource never binds it: binding is
the executor's business.

Byte counts come from the specs of what is resident (:meth:`ResourcePool.resident_bytes`),
not from a formula.
"""

from __future__ import annotations

from collections.abc import Iterable

import moderngl
import numpy as np

from ..errors import GLError
from .specs import FramebufferSpec, TextureSpec


class ResourcePool:
    """One GL object per (role, spec) of texture or framebuffer, and per role of vertex
    buffer."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        # moderngl re-binds "the last used framebuffer" after creating or clearing one; before
        # a framebuffer is freed the default one is bound, so a freed name is never re-bound.
        self._home = ctx.detect_framebuffer(0)
        self._textures: dict[tuple[str, TextureSpec], object] = {}
        self._framebuffers: dict[tuple[str, FramebufferSpec], tuple] = {}  # (attached, fbo)
        self._buffers: dict[str, moderngl.Buffer] = {}
        self.generation = 0  # bumps whenever a buffer is re-allocated (vertex arrays follow)

    # -- textures ----------------------------------------------------------------------------

    def texture(self, role: str, spec: TextureSpec):
        """The object of ``role`` as ``spec``, created on first use."""
        obj = self._textures.get((role, spec))
        if obj is None:
            obj = self._textures[role, spec] = self._create(spec)
        return obj

    def _create(self, spec: TextureSpec):
        ctx, size = self.ctx, tuple(spec.size)
        try:
            if spec.kind == "texture":
                obj = ctx.texture(size, spec.components, dtype=spec.dtype)
            elif spec.kind == "array":
                obj = ctx.texture_array((*size, spec.layers), spec.components, dtype=spec.dtype)
            elif spec.kind == "volume":
                obj = ctx.texture3d(size, spec.components, dtype=spec.dtype, alignment=1)
            elif spec.kind == "depth":
                obj = ctx.depth_texture(size)
            elif spec.kind == "renderbuffer":
                return ctx.renderbuffer(size, spec.components, dtype=spec.dtype)
            else:
                return ctx.depth_renderbuffer(size)
        except moderngl.Error as exc:
            what = " x ".join(map(str, size))
            raise GLError(f"cannot create a {what} {spec.kind} texture ({exc})") from None
        f = moderngl.LINEAR if spec.linear else moderngl.NEAREST
        obj.filter = (f, f)
        obj.repeat_x = obj.repeat_y = False
        if spec.kind == "volume":
            obj.repeat_z = False
        return obj

    def create(self, spec: TextureSpec):
        """A texture as ``spec`` that the pool does not hold (the caller releases it, or
        gives it to the pool: :meth:`swap`)."""
        return self._create(spec)

    def swap(self, role: str, spec: TextureSpec, obj):
        """Hold ``obj`` as the texture of ``role`` as ``spec``; returns the one it held
        (now the caller's, unreleased) or None."""
        old = self._textures.get((role, spec))
        self._textures[role, spec] = obj
        return old

    def find(self, role: str, spec: TextureSpec):
        """The resident object of ``role`` as ``spec``, or None."""
        return self._textures.get((role, spec))

    def get(self, role: str, spec: TextureSpec):
        """The resident object of ``role`` as ``spec`` (KeyError when there is none)."""
        return self._textures[role, spec]

    # -- framebuffers --------------------------------------------------------------------

    def framebuffer(
        self, name: str, spec: FramebufferSpec, textures: dict[str, TextureSpec]
    ) -> moderngl.Framebuffer:
        """The framebuffer ``name`` as ``spec``, over the resident attachments its roles name
        (as ``textures`` specifies them); re-created when an attachment object changed."""
        attach = tuple(self.get(r, textures[r]) for r in spec.color)
        depth = None if spec.depth is None else self.get(spec.depth, textures[spec.depth])
        attached = (*attach, depth)
        entry = self._framebuffers.get((name, spec))
        if entry is not None and all(a is b for a, b in zip(entry[0], attached, strict=True)):
            return entry[1]
        if entry is not None:
            self._release_framebuffer((name, spec))
        fbo = self.ctx.framebuffer(color_attachments=list(attach), depth_attachment=depth)
        fbo.depth_mask = spec.depth_mask
        self._framebuffers[name, spec] = (attached, fbo)
        return fbo

    # -- buffers -----------------------------------------------------------------------------

    def buffer(self, role: str, data: np.ndarray, least: int = 1 << 12) -> moderngl.Buffer:
        """The vertex buffer of ``role`` holding ``data``; grown (doubling) only when it does
        not fit."""
        buf = self._buffers.get(role)
        nbytes = data.nbytes
        if buf is None or buf.size < nbytes:
            if buf is not None:
                buf.release()
            buf = self.ctx.buffer(reserve=max(least, 1 << max(nbytes - 1, 1).bit_length()))
            self._buffers[role] = buf
            self.generation += 1
        if nbytes:
            buf.write(data.tobytes())
        return buf

    def get_buffer(self, role: str) -> moderngl.Buffer:
        return self._buffers[role]

    # -- release -----------------------------------------------------------------------------

    def retain(self, textures: Iterable, framebuffers: Iterable, buffers: Iterable) -> None:
        """Release every texture and framebuffer whose (role, spec) and every buffer whose
        role is not in the given sets."""
        keep_fb = set(framebuffers)
        for key in [k for k in self._framebuffers if k not in keep_fb]:
            self._release_framebuffer(key)
        keep = set(textures)
        for key in [k for k in self._textures if k not in keep]:
            self._release_texture(key)
        keep_buf = set(buffers)
        for role in [r for r in self._buffers if r not in keep_buf]:
            self._buffers.pop(role).release()
            self.generation += 1

    def _release_framebuffer(self, key) -> None:
        self._home.use()
        self._framebuffers.pop(key)[1].release()

    def _release_texture(self, key) -> None:
        obj = self._textures[key]
        for fb in [k for k, e in self._framebuffers.items() if any(a is obj for a in e[0])]:
            self._release_framebuffer(fb)
        self._textures.pop(key)
        obj.release()

    def release(self) -> None:
        """Free every GL object this pool owns."""
        self.retain((), (), ())

    # -- accounting --------------------------------------------------------------------------

    def resident_bytes(self, roles=None) -> int:
        """Bytes of all the resident render targets (data textures not counted), or of every
        resident texture of ``roles``."""
        if roles is not None:
            return sum(s.nbytes for r, s in self._textures if r in roles)
        return sum(s.nbytes for _, s in self._textures if s.target)
