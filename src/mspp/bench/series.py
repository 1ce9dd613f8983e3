"""``mspp bench --table series``: what a new time step costs a frame.

Two series: Engine rolled along x (every step differs in every block) and a synthetic cube
(512^3 by default) whose blob moves from step to step. For each, one run measures, at one view:

- a frame of the same volume again (its texture and empty-space blocks reused),
- a frame of a new step each frame (its upload and blocks included, as a renderer given new
  volumes renders),
- a frame of a new step each frame as a player draws a series (:func:`mspp.load_series`
  iterated with the renderer, :meth:`~mspp.series.Series.playing`): the background reader
  takes step k+1, its empty-space blocks, and writes it into a spare texture
  (:mod:`mspp.gpu.staging`) while step k is drawn,
- the raw upload of a step's bytes into a 3-D texture (``Texture3D.write``, finished),
- the step's empty-space blocks with NumPy (:func:`mspp.emptyspace.block_min_max`) and with
  the GPU compute pass (:mod:`mspp.gpu.occupancy`).

The steps are made in memory before timing, so reading files is not counted (a file series
adds its reader's time; ``mspp render --series`` reads step k+1 while step k renders only
where a Dask cluster is given).
"""

from __future__ import annotations

import csv
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..emptyspace import block_min_max
from ..frame import SHADERS
from ..gpu.occupancy import BlockReducer
from ..gpu.upload import plan_upload
from ..renderer import Renderer
from ..scene import RenderSettings, Volume
from .runner import BenchScene, RunOptions

__all__ = ["SeriesRun", "engine_series", "run_series", "synthetic_series", "write_series_csv"]

STEPS = 4  # distinct steps cycled through (each frame differs from the one before)


@dataclass(frozen=True)
class SeriesRun:
    """One series' figures, ms (means over the timed frames)."""

    name: str
    dims: tuple[int, int, int]
    same_ms: float
    new_ms: float
    played_ms: float
    same_main_ms: float  # CPU time of the frame's own thread per same-volume frame
    played_main_ms: float  # the same per played frame
    same_queued_ms: float  # time the frame's thread was ready but waited for a core, per frame
    played_queued_ms: float  # (NaN where Linux's schedstat is not there)
    upload_ms: float
    blocks_numpy_ms: float
    blocks_gpu_ms: float
    occupancy: str  # where the renderer computed the blocks ("numpy" or "gpu")

    @property
    def added(self) -> float:
        """What a new step adds to the frame, as a fraction of the frame's own time."""
        return self.new_ms / self.same_ms - 1.0

    @property
    def played_added(self) -> float:
        """The same for a series played (its steps and blocks read ahead)."""
        return self.played_ms / self.same_ms - 1.0

    @property
    def played_main_added(self) -> float:
        """What a played step adds to the CPU time of the frame's own thread (the wall-clock
        figure where the reader thread has a core of its own)."""
        return self.played_main_ms / self.same_main_ms - 1.0


def engine_series(scene: BenchScene, steps: int = STEPS) -> list[Volume]:
    """``scene``'s volume rolled along x by ``k / steps`` of its width, ``k < steps``, with
    its window."""
    v = scene.volume
    nx = v.dims[0]
    return [
        Volume(np.roll(v.data, k * nx // steps, axis=2), v.spacing, v.effective_window, v.name)
        for k in range(steps)
    ]


def synthetic_series(side: int, steps: int = STEPS) -> list[Volume]:
    """A ``side``^3 uint8 cube: a soft ball on a faint floor, the ball moving along x."""
    r = np.arange(side, dtype=np.float32) / side
    out = []
    for k in range(steps):
        cx = 0.3 + 0.4 * k / max(steps - 1, 1)
        dx2, dy2 = (r - cx) ** 2, (r - 0.5) ** 2
        data = np.empty((side, side, side), dtype=np.uint8)
        for z in range(side):  # plane by plane: no side^3 float temporary
            d2 = dy2[:, None] + dx2[None, :] + (r[z] - 0.5) ** 2
            plane = np.clip(255.0 * (1.0 - d2 / 0.06), 0.0, 255.0)
            plane[: side // 8] = 40.0  # the floor (rows at low y)
            data[z] = plane.astype(np.uint8)
        out.append(Volume(data, window=(0.0, 255.0), name="synthetic"))
    return out


def thread_times() -> tuple[float, float]:
    """The calling thread's (CPU, waiting for a core while ready to run) seconds so far; the
    second from Linux's ``schedstat``, NaN without it. Waiting for a core means another
    process (or thread) had the cores: a figure taken meanwhile is not a quiet machine's."""
    cpu = time.thread_time()
    try:
        with open(f"/proc/self/task/{threading.get_native_id()}/schedstat") as f:
            queued = int(f.read().split()[1]) / 1e9
    except (OSError, ValueError, IndexError):
        queued = float("nan")
    return cpu, queued


def _mean(fn: Callable[[int], object], count: int) -> float:
    """Mean ms of ``fn(i)`` over ``i < count`` (the steps differ in what they draw, so each
    kind of frame is averaged over the same steps)."""
    total = 0.0
    for i in range(count):
        t0 = time.perf_counter()
        fn(i)
        total += time.perf_counter() - t0
    return total / count * 1e3


def run_series(
    name: str,
    steps: list[Volume],
    scene: BenchScene,
    opts: RunOptions,
    slices: int,
    slices_per_pass: int,
    advance: Callable[[str], None] | None = None,
) -> SeriesRun:
    """Time ``steps`` (distinct volumes of one shape) at ``scene``'s view: fused MSPP,
    ``slices`` slices, ``slices_per_pass`` per pass."""
    step = advance or (lambda text: None)
    settings = RenderSettings(
        method="mspp-fused",
        slices=slices,
        slices_per_pass=slices_per_pass,
        light_size=opts.light_size,
        precision=opts.precision,
        background=opts.background,
    )
    kw = {"tf": scene.tf, "camera": scene.camera, "light": scene.light}
    with Renderer(size=opts.size, settings=settings) as r:
        for v in steps[:2] * max(1, opts.warmup):  # shaders, formats, a new step's paths
            r.render(v, **kw)

        def fresh(i: int) -> Volume:  # a new Volume, as a reader makes one: range unknown
            v = steps[i % len(steps)]
            return Volume(v.data, v.spacing, v.window, v.name)

        same_ms = new_ms = same_cpu = same_queued = 0.0
        for i in range(opts.frames):  # each step drawn new, then again: the same volume
            v = fresh(i + 1)
            new_ms += _mean(lambda _, v=v: r.render(v, **kw), 1)
            before = thread_times()
            same_ms += _mean(lambda _, v=v: r.render(v, **kw), 1)
            after = thread_times()
            same_cpu += after[0] - before[0]
            same_queued += after[1] - before[1]
            step(f"{name}: new step, same again")
        same_ms, new_ms = same_ms / opts.frames, new_ms / opts.frames
        same_main_ms = same_cpu / opts.frames * 1e3
        same_queued_ms = same_queued / opts.frames * 1e3
        # played: one series of the steps cycled, each frame's step read ahead (its first is
        # not, and is not timed)
        from ..series import load_series

        cycled = [steps[i % len(steps)].data for i in range(1, opts.frames + 2)]
        series = load_series(cycled, spacing=steps[0].spacing).with_window(_window(steps))
        played = series.playing(r)
        r.render(next(played), **kw)
        before = thread_times()  # the frame's thread: what the reader thread took off it
        played_ms = _mean(lambda _: r.render(next(played), **kw), opts.frames)
        after = thread_times()
        played_main_ms = (after[0] - before[0]) / opts.frames * 1e3
        played_queued_ms = (after[1] - before[1]) / opts.frames * 1e3
        played.close()
        step(f"{name}: played")
        up = plan_upload(steps[1])
        tex = r.ctx.texture3d(steps[1].dims, up.components, dtype=up.dtype, alignment=1)
        array = np.ascontiguousarray(up.array)

        def upload():
            tex.write(array)
            r.ctx.finish()

        upload_ms = _mean(lambda _: upload(), opts.frames)
        numpy_ms = _mean(lambda _: block_min_max(steps[1].data, up.texel_scale), opts.frames)
        reducer = BlockReducer(r.ctx, SHADERS)
        reducer.min_max(tex, steps[1].dims, up)  # compiled for this format
        gpu_ms = _mean(lambda _: reducer.min_max(tex, steps[1].dims, up), opts.frames)
        reducer.release()
        tex.release()
        where = "gpu" if r._gpu_blocks() else "numpy"
    return SeriesRun(
        name,
        steps[0].dims,
        same_ms,
        new_ms,
        played_ms,
        same_main_ms,
        played_main_ms,
        same_queued_ms,
        played_queued_ms,
        upload_ms,
        numpy_ms,
        gpu_ms,
        where,
    )


def _window(steps: list[Volume]) -> tuple[float, float]:
    """The series' window: its first step's."""
    return steps[0].effective_window


def series_markdown(
    runs: list[SeriesRun], header: dict[str, str], opts: RunOptions, cpu: str, slices: int, n: int
) -> str:
    lines = [
        "# Time series: what a new step costs a frame",
        "",
        f"- command: `{header['command']}`",
        f"- date: {header['date']}; mspp {header['version']}; {header['gl']}",
        f"- frames: fused MSPP n = {n}, {slices} slices, {opts.size[0]}x{opts.size[1]}, light"
        f" buffer {opts.light_size}; means of {opts.frames} frames, one view",
        f"- machine: {cpu}",
        "- new step: each frame another step (its upload and empty-space blocks included);"
        " played: the same from a series played with the renderer, which reads each step,"
        " its blocks and its texture upload in the background while the one before is drawn"
        " (main CPU: the CPU time of the frame's own thread per frame, same and played,"
        " and what a played step adds to it; queued: the time that thread was ready to run"
        " but waited for a core, per frame, same and played: other processes on the machine,"
        " whose figures are then not a quiet machine's);"
        " same: that step drawn again right after (its texture and blocks reused);"
        " upload: `Texture3D.write` of a step's bytes, finished;"
        " blocks: the step's per-block min / max with NumPy and with the GPU compute pass"
        " (the renderer took the one in the last column)",
        "",
        "| Series | Dims | Same (ms) | New step (ms) | Added | Played (ms) | Added |"
        " Main CPU, same / played (ms) | CPU added | Main queued, same / played (ms) |"
        " Upload (ms) | Blocks NumPy (ms) | Blocks GPU (ms) | Renderer's blocks |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
        " --- |",
    ]
    for run in runs:
        lines.append(
            f"| {run.name} | {'x'.join(map(str, run.dims))} | {run.same_ms:.1f}"
            f" | {run.new_ms:.1f} | {100 * run.added:+.0f}% | {run.played_ms:.1f}"
            f" | {100 * run.played_added:+.0f}%"
            f" | {run.same_main_ms:.1f} / {run.played_main_ms:.1f}"
            f" | {100 * run.played_main_added:+.0f}%"
            f" | {run.same_queued_ms:.1f} / {run.played_queued_ms:.1f} | {run.upload_ms:.1f}"
            f" | {run.blocks_numpy_ms:.1f} | {run.blocks_gpu_ms:.1f} | {run.occupancy} |"
        )
    return "\n".join(lines) + "\n"


def write_series_csv(path: Path, runs: list[SeriesRun]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "series",
                "dims",
                "same_ms",
                "new_ms",
                "added",
                "played_ms",
                "played_added",
                "same_main_cpu_ms",
                "played_main_cpu_ms",
                "same_main_queued_ms",
                "played_main_queued_ms",
                "upload_ms",
                "blocks_numpy_ms",
                "blocks_gpu_ms",
                "occupancy",
            ]
        )
        for run in runs:
            w.writerow(
                [
                    run.name,
                    "x".join(map(str, run.dims)),
                    f"{run.same_ms:.3f}",
                    f"{run.new_ms:.3f}",
                    f"{run.added:.4f}",
                    f"{run.played_ms:.3f}",
                    f"{run.played_added:.4f}",
                    f"{run.same_main_ms:.3f}",
                    f"{run.played_main_ms:.3f}",
                    f"{run.same_queued_ms:.3f}",
                    f"{run.played_queued_ms:.3f}",
                    f"{run.upload_ms:.3f}",
                    f"{run.blocks_numpy_ms:.3f}",
                    f"{run.blocks_gpu_ms:.3f}",
                    run.occupancy,
                ]
            )
