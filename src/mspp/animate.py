"""Turntables: ``K`` frames around the orbit written as an animated GIF or an MP4 (imageio),
at a chosen frame rate, the elevation optionally swinging up and down once per turn.

The renderer and its GPU resources are reused for every frame; the file is written to a
temporary name beside the target and renamed at the end, so an interrupted run leaves no
half-written animation.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import math

import numpy as np

from .errors import InputError
from .output import atomic_output
from .renderer import Renderer
from .scene import Camera, Volume

ANIMATION_SUFFIXES = (".gif", ".mp4")
MAX_ELEVATION_SWEEP = 89.0
"""The largest elevation swing (degrees) on either side of the camera's elevation."""
MAX_FPS = 120.0
DEFAULT_FPS = 24.0


def orbit(camera: Camera, frames: int, elevation_sweep: float = 0.0) -> list[Camera]:
    """``frames`` cameras a full turn of azimuth apart, starting at ``camera``; with
    ``elevation_sweep`` the elevation swings ``elevation + sweep * sin(2 pi k / frames)``, once
    up and down per turn, so that the loop closes."""
    if frames < 1:
        raise InputError(f"a turntable needs at least 1 frame, got {frames}")
    if not 0.0 <= elevation_sweep <= MAX_ELEVATION_SWEEP:
        raise InputError(
            f"the elevation sweep must lie in [0, {MAX_ELEVATION_SWEEP:g}] degrees,"
            f" got {elevation_sweep!r}"
        )
    return [
        replace(
            camera,
            azimuth=camera.azimuth + 360.0 * k / frames,
            elevation=camera.elevation + elevation_sweep * math.sin(2.0 * math.pi * k / frames),
        )
        for k in range(frames)
    ]


def write_turntable(
    renderer: Renderer,
    volume: Volume,
    path: str | Path,
    frames: int,
    *,
    camera: Camera | None = None,
    fps: float = DEFAULT_FPS,
    elevation_sweep: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
    **render_kwargs,
) -> None:
    """Render ``frames`` views around the orbit (:func:`orbit`) and write them to ``path``
    (.gif or .mp4) at ``fps`` frames per second.

    ``progress(done, total)`` is called after each frame; other keywords go to
    :meth:`Renderer.render`. A GIF stores frame times in hundredths of a second, so its rate
    is ``100 / round(100 / fps)``.
    """
    check_animation(path, fps)
    transparent = render_kwargs.get("transparent")
    if renderer.settings.transparent if transparent is None else transparent:
        raise InputError("a turntable (GIF, MP4) has no alpha channel: drop transparent")
    images = []
    for k, cam in enumerate(orbit(camera or Camera(), frames, elevation_sweep)):
        images.append(renderer.render(volume, camera=cam, **render_kwargs))
        if progress is not None:
            progress(k + 1, frames)
    save_animation(path, images, fps)


def check_animation(path: str | Path, fps: float) -> None:
    """Raise :class:`InputError` unless ``path`` is a .gif or .mp4 and ``fps`` a frame rate
    in (0, :data:`MAX_FPS`]."""
    path = Path(path)
    if path.suffix.lower() not in ANIMATION_SUFFIXES:
        raise InputError(
            f"an animation (turntable, series) is written as"
            f" {' or '.join(ANIMATION_SUFFIXES)}: {path}"
        )
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise InputError(f"the frame rate must lie in (0, {MAX_FPS:g}] per second, got {fps!r}")


def save_animation(path: str | Path, images: Iterable[np.ndarray], fps: float) -> None:
    """Write ``images`` (``(H, W, 4)`` uint8, in order) to ``path`` (.gif or .mp4, written
    atomically) at ``fps`` frames per second."""
    with animation_writer(path, fps) as add:
        for img in images:
            add(img)


@contextmanager
def animation_writer(path: str | Path, fps: float) -> Iterator[Callable[[np.ndarray], None]]:
    """Yield ``add(image)``, which appends a frame (``(H, W, 4)`` uint8) to the animation
    ``path`` (.gif or .mp4) at ``fps``. MP4 frames go to the encoder as they come (a long
    series holds one frame); a GIF's are kept until the end, as its writer needs them all. The
    file is written atomically: an error leaves none."""
    import imageio.v2 as iio2
    import imageio.v3 as iio

    check_animation(path, fps)
    path = Path(path)
    with atomic_output(path) as tmp:
        if path.suffix.lower() == ".gif":
            frames: list[np.ndarray] = []
            yield frames.append
            duration = 10 * max(1, round(100 / fps))  # ms, in whole hundredths
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=duration, loop=0)
            return
        # H.264 through the ffmpeg binary that imageio-ffmpeg ships
        with iio2.get_writer(
            tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8, macro_block_size=1
        ) as w:

            def add(img: np.ndarray) -> None:
                h, w_ = img.shape[:2]  # yuv420p needs even sides
                w.append_data(np.ascontiguousarray(img[: h - h % 2, : w_ - w_ % 2, :3]))

            yield add
