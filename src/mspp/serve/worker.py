"""The render thread of ``mspp serve``: one GL context for the process, one frame at a time.

llvmpipe (and any single GL context) renders one frame at a time, and a context belongs to the
thread that made it current, so one worker thread creates the :class:`mspp.Renderer` and runs
every render; the event loop awaits the result and goes on serving meanwhile. Sessions queue at
most one job each (:mod:`.server`'s frame loop awaits its frame before asking for the next), so
the queue is never longer than the number of clients. Images are encoded on the event loop's
default executor, so the render thread starts the next frame meanwhile.
"""

from __future__ import annotations

import asyncio
import io
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from PIL import Image

from ..renderer import Renderer
from ..scene import RenderSettings
from .session import INTERACTIVE_QUALITY, FrameJob

PNG_COMPRESS_LEVEL = 3
"""zlib level of the still frames: a 512x512 frame in ~15 ms, within a few percent of level
6's size (the default, twice as slow)."""


@dataclass(frozen=True)
class Frame:
    """An encoded frame and what the page is told about it."""

    data: bytes
    mime: str
    wait_ms: float
    render_ms: float
    encode_ms: float


def encode(image: np.ndarray, fmt: str) -> tuple[bytes, str]:
    """An ``(H, W, 4)`` uint8 frame as JPEG (:data:`INTERACTIVE_QUALITY`) or PNG bytes, without
    its alpha (the frame is opaque on its background)."""
    buf = io.BytesIO()
    rgb = Image.fromarray(np.ascontiguousarray(image[..., :3]))
    if fmt == "jpeg":
        rgb.save(buf, "JPEG", quality=INTERACTIVE_QUALITY)
        return buf.getvalue(), "image/jpeg"
    rgb.save(buf, "PNG", compress_level=PNG_COMPRESS_LEVEL)
    return buf.getvalue(), "image/png"


class RenderWorker:
    """The thread that owns the GL context and renders every session's frames.

    Parameters
    ----------
    size : (W, H)
        The renderer's initial size (each job gives its own).
    settings : RenderSettings
        The renderer's default settings.
    """

    def __init__(self, size: tuple[int, int], settings: RenderSettings):
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mspp-render")
        try:
            self.renderer: Renderer = self._thread.submit(self._create, size, settings).result()
        except BaseException:
            self._thread.shutdown()
            raise
        self.frames = 0
        self.coarse_renderer: Renderer | None = None  # made on the render thread when needed

    @staticmethod
    def _create(size, settings, ctx=None) -> Renderer:
        r = Renderer(size, settings=settings, ctx=ctx)
        # preview and still frames of a few sizes alternate: each keeps its own buffers
        r.keep_frames = 4
        return r

    @property
    def max_targets(self) -> int:
        """The GPU's colour attachments (bounds the slices per pass a session may set)."""
        return self.renderer.max_targets

    def render_now(self, job: FrameJob) -> np.ndarray:
        """Render ``job`` on the render thread and wait (start-up, before the event loop)."""
        return self._thread.submit(self._render, job).result()[0]

    def _render(self, job: FrameJob) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        r = self.renderer
        if job.coarse:  # a pyramid level's previews: their own renderer on the same context
            if self.coarse_renderer is None:
                self.coarse_renderer = self._create(job.size, r.settings, ctx=r.ctx)
            r = self.coarse_renderer
        image = r.render(job.volume, size=job.size, **job.kwargs)
        self.frames += 1
        return image, (time.perf_counter() - t0) * 1e3

    async def render(self, job: FrameJob) -> Frame:
        """Render and encode ``job`` without blocking the event loop (``wait_ms``: the time
        it queued behind other sessions' frames)."""
        loop = asyncio.get_running_loop()
        t0 = time.perf_counter()
        image, render_ms = await loop.run_in_executor(self._thread, self._render, job)
        t1 = time.perf_counter()
        data, mime = await loop.run_in_executor(None, encode, image, job.format)
        t2 = time.perf_counter()
        wait_ms = max(0.0, (t1 - t0) * 1e3 - render_ms)
        return Frame(data, mime, wait_ms, render_ms, (t2 - t1) * 1e3)

    def _release(self) -> None:
        if self.coarse_renderer is not None:
            self.coarse_renderer.release()
        self.renderer.release()

    def close(self) -> None:
        """Release the renderer's GL objects and its context on the render thread, then end
        the thread."""
        try:
            self._thread.submit(self._release).result()
        finally:
            self._thread.shutdown()
