"""GPU resources created on demand from their specs, cached by role, released in one place.

A frame plan declares the specs it needs by role (:mod:`mspp.gpu.specs`); :class:`ResourcePool`
keeps one GL object per role, re-creates it when the role's spec changes, and
:meth:`ResourcePool.retain` releases every role a frame no longer declares (framebuffers
first, then their attachments). Getting a resource never binds it: binding is the executor's
business.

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
    """One GL object per role, kept while its spec stays the same."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        # moderngl re-binds "the last used framebuffer" after creating or clearing one; before
        # a framebuffer is freed the default one is bound, so a freed name is never re-bound.
        self._home = ctx.detect_framebuffer(0)
        self._textures: dict[str, tuple[TextureSpec, object]] = {}
        self._framebuffers: dict[str, tuple[FramebufferSpec, tuple, moderngl.Framebuffer]] = {}
        self._buffers: dict[str, moderngl.Buffer] = {}
        self.generation = 0  # bumps whenever a buffer is re-allocated (vertex arrays follow)

    # -- textures ----------------------------------------------------------------------------

    def texture(self, role: str, spec: TextureSpec):
        """The object of ``role``, created (or re-created, when the spec changed) as ``spec``."""
        entry = self._textures.get(role)
        if entry is not None and entry[0] == spec:
            return entry[1]
        if entry is not None:
            self._release_texture(role)
        obj = self._create(spec)
        self._textures[role] = (spec, obj)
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

    def get(self, role: str):
        """The resident object of ``role`` (KeyError when there is none)."""
        return self._textures[role][1]

    def spec(self, role: str) -> TextureSpec | None:
        """The spec of the resident ``role``, or None."""
        entry = self._textures.get(role)
        return None if entry is None else entry[0]

    # -- framebuffers --------------------------------------------------------------------

    def framebuffer(self, name: str, spec: FramebufferSpec) -> moderngl.Framebuffer:
        """The framebuffer ``name`` over the resident attachments ``spec`` names; re-created
        when the spec or an attachment object changed."""
        attach = tuple(self.get(r) for r in spec.color)
        depth = None if spec.depth is None else self.get(spec.depth)
        key = (*attach, depth)
        entry = self._framebuffers.get(name)
        if (
            entry is not None
            and entry[0] == spec
            and all(a is b for a, b in zip(entry[1], key, strict=True))
        ):
            return entry[2]
        if entry is not None:
            self._release_framebuffer(name)
        fbo = self.ctx.framebuffer(color_attachments=list(attach), depth_attachment=depth)
        fbo.depth_mask = spec.depth_mask
        self._framebuffers[name] = (spec, key, fbo)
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

    def retain(self, textures: Iterable[str], framebuffers: Iterable[str], buffers=None) -> None:
        """Release every texture, framebuffer (and, when ``buffers`` is given, buffer) role not
        in the given sets."""
        keep_fb = set(framebuffers)
        for name in [n for n in self._framebuffers if n not in keep_fb]:
            self._release_framebuffer(name)
        keep = set(textures)
        for role in [r for r in self._textures if r not in keep]:
            self._release_texture(role)
        if buffers is not None:
            keep_buf = set(buffers)
            for role in [r for r in self._buffers if r not in keep_buf]:
                self._buffers.pop(role).release()
                self.generation += 1

    def _release_framebuffer(self, name: str) -> None:
        self._home.use()
        self._framebuffers.pop(name)[2].release()

    def _release_texture(self, role: str) -> None:
        obj = self._textures[role][1]
        for name in [n for n, e in self._framebuffers.items() if any(a is obj for a in e[1])]:
            self._release_framebuffer(name)
        self._textures.pop(role)
        obj.release()

    def release(self) -> None:
        """Free every GL object this pool owns."""
        self.retain((), (), ())

    # -- accounting --------------------------------------------------------------------------

    def resident_bytes(self) -> int:
        """Bytes of the resident render targets (data textures not counted)."""
        return sum(s.nbytes for s, _ in self._textures.values() if s.target)

    def resident(self) -> dict[str, TextureSpec]:
        """The resident textures' specs by role."""
        return {r: s for r, (s, _) in self._textures.items()}

    def counts(self) -> dict[str, int]:
        """Live objects this pool owns, by kind."""
        return {
            "textures": len(self._textures),
            "framebuffers": len(self._framebuffers),
            "buffers": len(self._buffers),
        }
