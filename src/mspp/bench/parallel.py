"""``mspp bench --table parallel``: frames per second of an orbit rendered serially in this
process and frame-parallel on 1 and 2 (or more) Dask worker processes on this machine
(:mod:`mspp.distributed`, ALGORITHMS.md §10).

Every run renders the same orbit of the same scene at the same settings, and the Dask runs'
images are checked against the serial ones bit for bit. A run's time is from the batch's
submission to its last image back (the volume's scatter included), after a warm-up batch that
gives every worker its context, shaders and volume texture; starting the cluster is not
counted, and is reported apart.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MsppError
from ..renderer import Renderer
from ..scene import RenderSettings
from .runner import BenchScene, RunOptions, orbit

__all__ = ["ParallelRun", "run_parallel", "write_parallel_csv", "write_parallel_markdown"]


@dataclass(frozen=True)
class ParallelRun:
    """One way of rendering the orbit: ``workers`` 0 is serial, in this process."""

    workers: int
    frames: int
    seconds: float
    startup_seconds: float

    @property
    def label(self) -> str:
        if self.workers == 0:
            return "serial, in this process"
        return f"Dask, {self.workers} worker{'s' * (self.workers > 1)}"

    @property
    def fps(self) -> float:
        return self.frames / self.seconds


def run_parallel(
    scene: BenchScene,
    opts: RunOptions,
    workers: Sequence[int] = (1, 2),
    advance: Callable[[str], None] | None = None,
) -> list[ParallelRun]:
    """Time ``opts.frames`` frames of an orbit of ``scene`` serially, then on each count of
    local Dask workers; raises :class:`MsppError` should a Dask image differ from the serial
    one."""
    from ..distributed import connect, render_frames

    settings = RenderSettings(
        light_size=opts.light_size,
        precision=opts.precision,
        background=opts.background,
        preintegrate=opts.preintegrate,
    )
    shared = {"tf": scene.tf, "light": scene.light}
    frames = [{"camera": c} for c in orbit(scene.camera, opts.frames)]
    warm = [{"camera": c} for c in orbit(scene.camera, max(1, opts.warmup))]
    step = advance or (lambda text: None)

    with Renderer(size=opts.size, settings=settings) as r:
        for f in warm:
            r.render(scene.volume, **shared, **f)
        t0 = time.perf_counter()
        serial = []
        for f in frames:
            serial.append(r.render(scene.volume, **shared, **f))
            step("serial")
        runs = [ParallelRun(0, len(frames), time.perf_counter() - t0, 0.0)]

    for n in workers:
        t0 = time.perf_counter()
        with connect(f"local:{n}") as client:
            client.wait_for_workers(n, timeout=120)
            startup = time.perf_counter() - t0
            kw = {"size": opts.size, "settings": settings, "shared": shared}
            render_frames(client, scene.volume, warm * n, **kw)
            t0 = time.perf_counter()
            images = render_frames(
                client, scene.volume, frames, **kw, progress=lambda d, t, n=n: step(f"{n} w")
            )
            seconds = time.perf_counter() - t0
        for k, (a, b) in enumerate(zip(images, serial, strict=True)):
            if not np.array_equal(a, b):
                raise MsppError(f"frame {k} on {n} Dask workers differs from the serial frame")
        runs.append(ParallelRun(n, len(frames), seconds, startup))
    return runs


def cpu_line() -> str:
    """What the runs shared: the CPUs this process may use and llvmpipe's thread count."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    lp = os.environ.get("LP_NUM_THREADS")
    threads = f"LP_NUM_THREADS={lp}" if lp else "llvmpipe's default threads (one per CPU)"
    return f"{cpus} CPUs usable by this process; {threads} in every process"


def write_parallel_markdown(
    path: Path, runs: list[ParallelRun], header: dict[str, str], scene: str, opts: RunOptions
) -> None:
    base = runs[0].fps
    lines = [
        "# Frame-parallel rendering on Dask distributed",
        "",
        f"- command: `{header['command']}`",
        f"- date: {header['date']}; mspp {header['version']}; {header['gl']}",
        f"- scene: {scene}, an orbit of {opts.frames} frames at {opts.size[0]}x{opts.size[1]},"
        f" light buffer {opts.light_size}",
        f"- machine: {cpu_line()}",
        "- every Dask image equals the serial one bit for bit (checked)",
        "",
        "| Run | Frames | Seconds | Frames/s | Speed-up | Cluster start (s) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for run in runs:
        start = f"{run.startup_seconds:.1f}" if run.workers else ""
        lines.append(
            f"| {run.label} | {run.frames} | {run.seconds:.2f} | {run.fps:.2f}"
            f" | {run.fps / base:.2f}x | {start} |"
        )
    path.write_text("\n".join(lines) + "\n")


def write_parallel_csv(path: Path, runs: list[ParallelRun]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["workers", "frames", "seconds", "fps", "startup_seconds"])
        for run in runs:
            w.writerow(
                [
                    run.workers,
                    run.frames,
                    f"{run.seconds:.4f}",
                    f"{run.fps:.4f}",
                    f"{run.startup_seconds:.3f}",
                ]
            )
