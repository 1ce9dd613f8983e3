"""``mspp bench --table overhead``: what a rendering pass costs the CPU.

At an 8x8 image with an 8x8 light buffer the GPU (here llvmpipe) has next to nothing to shade, so a
frame's wall time is the CPU's: planning the frame, issuing its GL commands, the driver's work per
pass, and the read-back. Divided by the frame's passes it gives the cost of a pass.

Beside the cases, in the same process and on the same context, runs the **raw moderngl floor**:
a loop that per pass binds one of two 8x8 framebuffers (alternating), binds the other one's
texture, sets a uniform and draws a full-screen triangle, which is the least a pass can cost
through moderngl on this driver. The cases' microseconds per pass are reported against it.

llvmpipe hands a pass's rasterisation to its own threads unless ``LP_NUM_THREADS=0``; the
hand-offs and wake-ups then blur a figure of microseconds, so this table is measured with
llvmpipe rasterising in the calling thread. The variable is read once, when the process's first
EGL display is set up (later contexts share its screen): :func:`prefer_single_thread` sets it
before the context exists and :func:`check_threading` checks, by counting llvmpipe's rasteriser
threads (named ``llvmpipe-N``), what was in effect.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import moderngl

from ..errors import MsppError
from ..renderer import Renderer
from .cases import Case, Table
from .runner import Advance, BenchScene, RunOptions, Summary, orbit, render_case

__all__ = [
    "FLOOR_PASSES",
    "LP_ENV",
    "CaseTiming",
    "OverheadRun",
    "RawFloor",
    "Threading",
    "check_threading",
    "prefer_single_thread",
    "rasteriser_threads",
    "run_overhead",
]

FLOOR_PASSES = 1024
"""Passes of one floor frame (about half-angle's 1025 at 512 slices); the read-back that ends it
is spread over them."""

LP_ENV = "LP_NUM_THREADS"
NOOP_ENV = "GALLIUM_NOOP"  # Mesa: a Gallium driver that validates state and draws nothing


def rasteriser_threads() -> int | None:
    """How many llvmpipe rasteriser threads this process has (its threads named ``llvmpipe-N``),
    or None where ``/proc/self/task`` cannot be read."""
    tasks = Path("/proc/self/task")
    if not tasks.is_dir():
        return None
    count = 0
    for comm in tasks.glob("*/comm"):
        try:
            count += comm.read_text().startswith("llvmpipe-")
        except OSError:  # a thread that ended meanwhile
            continue
    return count


@dataclass(frozen=True)
class Threading:
    """How the context rasterised: the header's line about ``LP_NUM_THREADS``.

    Parameters
    ----------
    renderer : str
        ``GL_RENDERER``.
    env : str or None
        ``LP_NUM_THREADS`` as the environment had it before the bench (None: unset, so the
        bench set it to 0).
    threads : int or None
        llvmpipe rasteriser threads found in the process (None: not llvmpipe, or unknown).
    """

    renderer: str
    env: str | None
    threads: int | None

    @property
    def llvmpipe(self) -> bool:
        return "llvmpipe" in self.renderer

    @property
    def single(self) -> bool | None:
        """Whether LP_NUM_THREADS=0 was in effect (None where it means nothing or is unknown)."""
        if not self.llvmpipe or self.threads is None:
            return None
        return self.threads == 0

    def describe(self) -> str:
        """One line for the report's header."""
        where = "set by the bench" if self.env is None else "from the environment"
        if not self.llvmpipe:
            return f"{LP_ENV}: not applicable, the GL renderer is not llvmpipe"
        if self.threads is None:
            return f"{LP_ENV}={os.environ.get(LP_ENV, self.env)} ({where}); in effect: unknown"
        if self.threads == 0:
            return (
                f"{LP_ENV}=0 in effect ({where}): llvmpipe rasterised in the calling thread"
                " (no llvmpipe-N threads in the process)"
            )
        return (
            f"{LP_ENV}=0 NOT in effect ({LP_ENV}={self.env} {where}): llvmpipe rasterised in"
            f" {self.threads} threads of its own, so the figures include the hand-offs to them"
        )


def prefer_single_thread() -> str | None:
    """Set ``LP_NUM_THREADS=0`` unless the environment sets it (call it before the process's
    first GL context); returns the environment's value, None when it had none."""
    before = os.environ.get(LP_ENV)
    os.environ.setdefault(LP_ENV, "0")
    return before


def check_threading(ctx: moderngl.Context, before: str | None) -> Threading:
    """What was in effect on ``ctx``; raise a one-line :class:`MsppError` when the bench asked
    for ``LP_NUM_THREADS=0`` (or the environment had 0) but llvmpipe has threads: its screen
    was made by an earlier context of this process, before the variable was set."""
    t = Threading(ctx.info["GL_RENDERER"], before, None)
    if not t.llvmpipe:
        return t
    t = Threading(t.renderer, before, rasteriser_threads())
    if t.threads and before in (None, "0"):
        raise MsppError(
            f"--table overhead needs llvmpipe rasterising in the calling thread, but this process"
            f" already made a GL context with {t.threads} rasteriser threads before {LP_ENV}=0"
            f" could take effect; run it in a new process ({LP_ENV}=0 mspp bench --table"
            " overhead)"
        )
    return t


class RawFloor:
    """The raw moderngl floor: per pass, bind one of two framebuffers (alternating), bind the
    other's colour texture, set a uniform and draw a full-screen triangle.

    Parameters
    ----------
    ctx : moderngl.Context
        The context the cases render on.
    size : tuple of int
        Target size ``(W, H)`` (the run's image size).
    """

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        shaders = resources.files(__package__) / "shaders"
        self.program = ctx.program(
            vertex_shader=(shaders / "floor.vert").read_text(),
            fragment_shader=(shaders / "floor.frag").read_text(),
        )
        self.program["u_source"] = 0
        self.gain = self.program["u_gain"]
        self.vao = ctx.vertex_array(self.program, [])
        self.textures = [ctx.texture(size, 4, dtype="f4") for _ in range(2)]
        self.framebuffers = [ctx.framebuffer(color_attachments=[t]) for t in self.textures]
        for fb in self.framebuffers:
            fb.use()
            fb.clear(1.0, 1.0, 1.0, 1.0)

    def frame(self, passes: int = FLOOR_PASSES) -> float:
        """Run ``passes`` passes and read the last target back; returns wall microseconds."""
        t0 = time.perf_counter()
        for i in range(passes):
            self.framebuffers[i % 2].use()
            self.textures[1 - i % 2].use(0)
            self.gain.value = 1.0 - 0.25 * (i % 2)  # a new value every pass
            self.vao.render(moderngl.TRIANGLES, vertices=3)
        self.framebuffers[(passes - 1) % 2].read(components=4, alignment=1)
        return (time.perf_counter() - t0) * 1e6

    def release(self) -> None:
        for obj in (*self.framebuffers, *self.textures, self.vao, self.program):
            obj.release()


@dataclass(frozen=True)
class CaseTiming:
    """One case's timed frames at one slice count.

    ``frame_us`` is the wall time of each whole :meth:`Renderer.render` call (read-back
    included); ``plan_ms`` and ``submit_ms`` are the renderer's own split of a frame where its
    :class:`~mspp.renderer.FrameStats` has them (empty otherwise).
    """

    case: Case
    slices: int
    frame_us: tuple[float, ...]
    passes: int
    draw_calls: int
    plan_ms: tuple[float, ...] = ()
    submit_ms: tuple[float, ...] = ()

    @property
    def frame(self) -> Summary:
        return Summary.of(self.frame_us)

    @property
    def us_per_pass(self) -> float:
        return self.frame.median / self.passes


@dataclass(frozen=True)
class OverheadRun:
    """Every case of the table and the floor on one dataset at one slice count."""

    dataset: str
    slices: int
    cases: tuple[CaseTiming, ...]
    floor_us: tuple[float, ...]  # microseconds per pass of each floor frame
    floor_passes: int = FLOOR_PASSES

    @property
    def floor(self) -> Summary:
        return Summary.of(self.floor_us)

    def ratio_to_floor(self, timing: CaseTiming) -> float:
        return timing.us_per_pass / self.floor.median

    def frame_ratio(self, method: str, n: int, base: str) -> float | None:
        """Median frame of ``method`` with ``n`` slices per pass over that of ``base``."""
        a = next(
            (t for t in self.cases if (t.case.method, t.case.slices_per_pass) == (method, n)), None
        )
        b = next((t for t in self.cases if t.case.method == base), None)
        return None if a is None or b is None else a.frame.median / b.frame.median


def _optional_ms(stats, name: str) -> float | None:
    value = getattr(stats, name, None)
    return None if value is None else float(value)


def run_overhead(
    r: Renderer,
    scenes: Sequence[BenchScene],
    table: Table,
    opts: RunOptions,
    advance: Advance | None = None,
) -> list[OverheadRun]:
    """Time every case of ``table`` and the floor, interleaved: per round one frame of each case
    (the round's view of the orbit) and then one floor frame; ``opts.warmup`` untimed rounds
    first, then ``opts.frames`` timed ones."""
    floor = RawFloor(r.ctx, opts.size)
    out = []
    try:
        for scene in scenes:
            views = orbit(scene.camera, opts.frames)
            for n in table.slices:
                frames: dict[str, list] = {c.label: [] for c in table.cases}
                floor_us = []
                for i in range(opts.warmup + opts.frames):
                    timed = i >= opts.warmup
                    view = views[(i - opts.warmup) % len(views)] if timed else views[i % len(views)]
                    for case in table.cases:
                        t0 = time.perf_counter()
                        render_case(r, scene, case, n, view, opts)
                        us = (time.perf_counter() - t0) * 1e6
                        if timed:
                            frames[case.label].append((us, r.stats))
                        _tick(advance, scene, case.key, n, timed)
                    us = floor.frame()
                    if timed:
                        floor_us.append(us / FLOOR_PASSES)
                    _tick(advance, scene, "floor", n, timed)
                timings = []
                for case in table.cases:
                    runs = frames[case.label]
                    plan = [_optional_ms(s, "plan_ms") for _, s in runs]
                    submit = [_optional_ms(s, "submit_ms") for _, s in runs]
                    timings.append(
                        CaseTiming(
                            case=case,
                            slices=n,
                            frame_us=tuple(us for us, _ in runs),
                            passes=max(s.passes for _, s in runs),
                            draw_calls=max(s.draw_calls for _, s in runs),
                            plan_ms=tuple(v for v in plan if v is not None),
                            submit_ms=tuple(v for v in submit if v is not None),
                        )
                    )
                out.append(OverheadRun(scene.name, n, tuple(timings), tuple(floor_us)))
    finally:
        floor.release()
    return out


def _tick(advance: Advance | None, scene: BenchScene, key: str, n: int, timed: bool) -> None:
    if advance is not None:
        advance(f"{scene.name} overhead {key} N={n} {'timed' if timed else 'warm-up'}")
