"""``mspp bench --table orbit``: what the light volume (:mod:`mspp.lightvolume`) buys an orbit.

A 36-frame orbit of the camera with the light fixed in world space (the transport of the light
does not change), rendered four ways, interleaved frame by frame so that a loaded machine slows
them alike: (a) fused MSPP reading the light volume, after its one build; (b) fused MSPP
without shadows; (c) fused MSPP with its own light passes (n = 16); (d) half-angle. The light
volume's build is timed on its own (the median of three builds of the same key, each forced by
a frame with another light in between; each ended by ``glFinish``). Per frame: the wall time of
``Renderer.render`` (planning, the GL commands and the read-back of a 512 x 512 image).

Targets (issue 17): (a) at most 1.3 x (b); (a) plus its build spread over the orbit's frames at
least 2 x faster than (c).
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..renderer import Renderer
from .parallel import cpu_line
from .runner import BenchScene, RunOptions, Summary, orbit

__all__ = ["ORBIT_CASES", "OrbitResult", "run_orbit", "write_orbit_csv", "write_orbit_markdown"]

ORBIT_CASES = (
    ("a", "fused MSPP n = 16, light volume", dict(method="mspp-fused", light_volume=True)),
    ("b", "fused MSPP n = 16, no shadows", dict(method="mspp-fused", shadows=False)),
    ("c", "fused MSPP n = 16, shadows", dict(method="mspp-fused")),
    ("d", "half-angle, shadows", dict(method="half-angle")),
)
"""The orbit's cases: key, label, render keywords."""


@dataclass(frozen=True)
class OrbitResult:
    """The per-frame times of each case (ms, by key), the build's times and the light
    volume's shape and memory."""

    frames: dict[str, Summary]
    builds: Summary
    count: int
    slices: int
    light_volume: tuple[int, int, int]
    light_volume_bytes: int
    rebuilt_in_orbit: int

    @property
    def amortised(self) -> float:
        """(a) plus its build spread over the orbit's frames, ms per frame."""
        return self.frames["a"].median + self.builds.median / self.count

    @property
    def overhead(self) -> float:
        """(a) over (b): what reading the light volume costs an unshadowed frame."""
        return self.frames["a"].median / self.frames["b"].median

    @property
    def speedup(self) -> float:
        """(c) over (a) amortised."""
        return self.frames["c"].median / self.amortised


def run_orbit(
    r: Renderer,
    scene: BenchScene,
    opts: RunOptions,
    slices: int,
    advance: Callable[[str], None] | None = None,
) -> OrbitResult:
    """Time ``opts.frames`` orbit frames of every case of :data:`ORBIT_CASES` (interleaved)
    and three builds of the light volume; the light is ``scene.light`` fixed in world space."""
    light = replace(scene.light, space="world")
    other = replace(light, direction=tuple(-np.asarray(light.direction, dtype=float)))
    r.keep_frames = len(ORBIT_CASES)  # interleaved: each case keeps its buffers
    kw = dict(
        tf=scene.tf,
        slices=slices,
        light_size=opts.light_size,
        precision=opts.precision,
        background=opts.background,
    )
    lv = dict(ORBIT_CASES[0][2])
    builds = []
    for i in range(2 * 3 + 1):  # first, shaders are compiled; then three timed builds of `light`
        r.render(scene.volume, camera=scene.camera, light=other if i % 2 else light, **kw, **lv)
        if i % 2 == 0 and i > 0:
            builds.append(r.stats.light_volume_ms)
        if advance:
            advance(f"light volume build {i + 1}")
    shape = r.stats.light_volume_shape
    nbytes = r.stats.light_volume_bytes
    cameras = orbit(scene.camera, opts.frames)
    times: dict[str, list[float]] = {k: [] for k, _, _ in ORBIT_CASES}
    rebuilt = 0
    for _ in range(opts.warmup):
        for _, _, case in ORBIT_CASES:
            r.render(scene.volume, camera=cameras[0], light=light, **kw, **case)
    for i, cam in enumerate(cameras):
        for key, label, case in ORBIT_CASES:
            r.render(scene.volume, camera=cam, light=light, **kw, **case)
            times[key].append(r.stats.wall_ms)
            rebuilt += int(r.stats.light_volume_built)
            if advance:
                advance(f"frame {i + 1}: {label}")
    return OrbitResult(
        frames={k: Summary.of(v) for k, v in times.items()},
        builds=Summary.of(builds),
        count=opts.frames,
        slices=slices,
        light_volume=shape,
        light_volume_bytes=nbytes,
        rebuilt_in_orbit=rebuilt,
    )


def orbit_rows(result: OrbitResult) -> list[tuple[str, str, str]]:
    """``(case, ms per frame, against (b))`` rows for the tables."""
    b = result.frames["b"].median
    rows = []
    for key, label, _ in ORBIT_CASES:
        s = result.frames[key]
        rows.append((f"({key}) {label}", f"{s.median:.1f}", f"{s.median / b:.2f}x"))
    rows.append(("(a) + build / frames", f"{result.amortised:.1f}", f"{result.amortised / b:.2f}x"))
    rows.append(("light volume build", f"{result.builds.median:.1f}", ""))
    return rows


def write_orbit_markdown(
    path: Path, result: OrbitResult, header: dict[str, str], scene: str, opts: RunOptions
) -> None:
    nx, ny, nz = result.light_volume
    ok_a = result.overhead <= 1.3
    ok_c = result.speedup >= 2.0
    lines = [
        "# The light volume over an orbit",
        "",
        f"- command: `{header['command']}`",
        f"- date: {header['date']}; mspp {header['version']}; {header['gl']}",
        f"- scene: {scene}, {result.count} frames of an orbit at {opts.size[0]}x{opts.size[1]},"
        f" {result.slices} slices, light buffer {opts.light_size}, light fixed in world space",
        f"- light volume: {nx} x {ny} x {nz}, {opts.precision},"
        f" {result.light_volume_bytes / 2**20:.1f} MiB; rebuilt during the orbit:"
        f" {result.rebuilt_in_orbit} times",
        f"- machine: {cpu_line()}",
        "- wall time per frame (planning, GL commands, read-back), median; cases interleaved",
        "",
        "| Case | ms per frame | against (b) |",
        "| --- | ---: | ---: |",
    ]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in orbit_rows(result)]
    lines += [
        "",
        f"- (a) / (b) = {result.overhead:.2f} (target at most 1.3: {'met' if ok_a else 'missed'})",
        f"- (c) / ((a) + build / {result.count}) = {result.speedup:.2f} (target at least 2:"
        f" {'met' if ok_c else 'missed'})",
    ]
    path.write_text("\n".join(lines) + "\n")


def write_orbit_csv(path: Path, result: OrbitResult) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "median_ms", "p25_ms", "p75_ms", "frames"])
        for key, label, _ in ORBIT_CASES:
            s = result.frames[key]
            w.writerow([f"({key}) {label}", *_quartiles(s), s.count])
        w.writerow(["build", *_quartiles(result.builds), result.builds.count])


def _quartiles(s: Summary) -> list[str]:
    return [f"{x:.3f}" for x in (s.median, s.p25, s.p75)]
