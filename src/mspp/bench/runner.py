"""Runs a benchmark: every case of every table at every slice count, over an orbit of views.

One :class:`~mspp.renderer.Renderer` (one context, one image size) renders everything, so
textures, targets and programs are created once and reused across frames (its
:attr:`~mspp.renderer.Renderer.keep_frames` covers the interleaved cases, so no case's frame
re-creates another's buffers). For each slice count
the cases of all the run's tables are *interleaved*: warm-up frames for every case first, then
timed frame ``i`` of every case before frame ``i + 1`` of any. Other load on the machine then
falls on all cases alike, so the ratios between cases (half-angle / MSPP, and shadowed /
unshadowed when Tables 1 and 2 run together) stay meaningful on a busy machine even when
absolute times do not.

Per frame the renderer reports GPU time (a timer query), wall time (read-back included), passes,
draw calls and buffer memory (:class:`~mspp.renderer.FrameStats`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..methods import METHODS
from ..renderer import FrameStats, Renderer
from ..scene import Camera, DirectionalLight, TransferFunction, Volume
from .cases import Case, Table

__all__ = [
    "BenchScene",
    "Measurement",
    "RunOptions",
    "Summary",
    "check_cases",
    "orbit",
    "render_count",
    "run_tables",
]

Advance = Callable[[str], None]
"""Progress callback: called once per rendered frame with a short description."""


@dataclass(frozen=True)
class RunOptions:
    """How every case is rendered and timed.

    Parameters
    ----------
    size : tuple of int
        Image size ``(W, H)``.
    light_size : int
        Light buffer resolution ``R``.
    frames : int
        Timed frames per case, spread evenly over a full orbit of azimuths.
    warmup : int
        Untimed frames per case before the timed ones (shader compilation, uploads, and
        llvmpipe's missing timer result for a context's first frame).
    precision : {"float32", "float16"}
        Eye and light buffer format.
    background : tuple of float
        sRGB background.
    preintegrate : bool
        Pre-integrated slabs (the default) or point-sampled slices, as the paper's
        (``--no-preintegration``).
    """

    size: tuple[int, int] = (512, 512)
    light_size: int = 512
    frames: int = 8
    warmup: int = 2
    precision: str = "float32"
    background: tuple[float, float, float] = (0.1, 0.1, 0.1)
    preintegrate: bool = True


@dataclass(frozen=True)
class BenchScene:
    """A dataset as the benchmark renders it: windowed volume, transfer function, the camera the
    orbit starts from, and the light."""

    name: str
    volume: Volume
    tf: TransferFunction
    camera: Camera
    light: DirectionalLight


def orbit(camera: Camera, frames: int) -> list[Camera]:
    """``frames`` cameras at evenly spaced azimuths over a full turn, starting at ``camera``."""
    return [replace(camera, azimuth=camera.azimuth + 360.0 * i / frames) for i in range(frames)]


@dataclass(frozen=True)
class Summary:
    """Median and spread of a list of times (NaNs, frames without a timer result, left out)."""

    median: float
    p25: float
    p75: float
    min: float
    max: float
    count: int

    @classmethod
    def of(cls, values: Sequence[float]) -> Summary:
        """Summarise ``values`` (all-NaN or empty gives NaNs and ``count == 0``)."""
        a = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
        if a.size == 0:
            nan = float("nan")
            return cls(nan, nan, nan, nan, nan, 0)
        p25, med, p75 = np.percentile(a, [25, 50, 75])
        return cls(float(med), float(p25), float(p75), float(a.min()), float(a.max()), int(a.size))


@dataclass(frozen=True)
class Measurement:
    """One cell of a table: a case at one slice count, all its timed frames.

    ``table`` is the table's key (``"1"``, ``"2"``, ``"custom"``) or a peer section's name
    (``"vtk"``); ``renderer`` is ``"mspp"`` or the peer. The counts (passes, draw calls, target
    switches, buffer bytes) are those of mspp's frames and ``None`` for a peer.
    """

    dataset: str
    table: str
    label: str
    description: str
    renderer: str
    method: str
    slices_per_pass: int
    shadows: bool
    slices: int
    gpu_ms: tuple[float, ...]
    wall_ms: tuple[float, ...]
    passes: int | None = None
    target_switches: int | None = None
    draw_calls: int | None = None
    buffer_bytes: int | None = None
    light_divisor: int = 1  # the case's light buffer side: the run's light size over this
    gpu: Summary = field(init=False, repr=False)
    wall: Summary = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gpu", Summary.of(self.gpu_ms))
        object.__setattr__(self, "wall", Summary.of(self.wall_ms))

    @classmethod
    def of_case(
        cls, dataset: str, table: str, case: Case, slices: int, stats: Sequence[FrameStats]
    ) -> Measurement:
        """From the renderer's statistics of the case's timed frames."""
        last = stats[-1]
        return cls(
            dataset=dataset,
            table=table,
            label=case.label,
            description=case.description,
            renderer="mspp",
            method=case.method,
            slices_per_pass=case.slices_per_pass,
            shadows=case.shadows,
            slices=slices,
            light_divisor=case.light_divisor,
            gpu_ms=tuple(s.gpu_ms for s in stats),
            wall_ms=tuple(s.wall_ms for s in stats),
            # the same for every view of these methods; the maximum, should one ever differ
            passes=max(s.passes for s in stats),
            target_switches=max(s.target_switches for s in stats),
            draw_calls=max(s.draw_calls for s in stats),
            buffer_bytes=last.buffer_bytes,
        )


def check_cases(tables: Sequence[Table], max_targets: int) -> None:
    """Raise :class:`~mspp.errors.InputError` before anything is timed if a case cannot run."""
    for t in tables:
        for c in t.cases:
            METHODS[c.method].check(c.slices_per_pass, max_targets, c.shadows)


def render_count(scenes: Sequence[BenchScene], tables: Sequence[Table], opts: RunOptions) -> int:
    """How many frames :func:`run_tables` renders (for a progress bar)."""
    per = opts.warmup + opts.frames
    return len(scenes) * sum(len(t.cases) * len(t.slices) * per for t in tables)


def render_case(
    r: Renderer, scene: BenchScene, case: Case, slices: int, camera: Camera, opts: RunOptions
) -> np.ndarray:
    """Render one frame of ``case``; :attr:`Renderer.stats` holds its statistics."""
    return r.render(
        scene.volume,
        tf=scene.tf,
        camera=camera,
        light=scene.light,
        method=case.method,
        slices=slices,
        slices_per_pass=case.slices_per_pass,
        shadows=case.shadows,
        light_size=max(opts.light_size // case.light_divisor, 1),
        precision=opts.precision,
        background=opts.background,
        preintegrate=opts.preintegrate,
    )


def run_tables(
    r: Renderer,
    scenes: Sequence[BenchScene],
    tables: Sequence[Table],
    opts: RunOptions,
    advance: Advance | None = None,
) -> list[Measurement]:
    """Measure every case of every table on every scene (see the module docstring).

    Parameters
    ----------
    r : Renderer
        The renderer, of size ``opts.size``.
    scenes, tables, opts
        What to render and how.
    advance : callable, optional
        Called after each frame (progress).

    Returns
    -------
    list of Measurement
        One per scene, table, slice count and case, in that order.
    """
    check_cases(tables, r.max_targets)
    out: list[Measurement] = []
    for scene in scenes:
        views = orbit(scene.camera, opts.frames)
        for n in sorted({n for t in tables for n in t.slices}):
            # every case of every table at this slice count, interleaved
            cells = [(t, c) for t in tables if n in t.slices for c in t.cases]
            stats: dict[tuple[str, str], list[FrameStats]] = {
                (t.key, c.label): [] for t, c in cells
            }
            for w in range(opts.warmup):
                for table, case in cells:
                    render_case(r, scene, case, n, views[w % len(views)], opts)
                    _tick(advance, scene, table, case, n, "warm-up")
            for view in views:
                for table, case in cells:
                    render_case(r, scene, case, n, view, opts)
                    stats[table.key, case.label].append(r.stats)
                    _tick(advance, scene, table, case, n, "timed")
            for table, case in cells:
                out.append(
                    Measurement.of_case(
                        scene.name, table.key, case, n, stats[table.key, case.label]
                    )
                )
    order = {t.key: i for i, t in enumerate(tables)}
    out.sort(key=lambda m: ([s.name for s in scenes].index(m.dataset), order[m.table], m.slices))
    return out


def _tick(advance, scene, table, case, n, phase) -> None:
    if advance is not None:
        advance(f"{scene.name} table {table.key} {case.label} {case.key} N={n} {phase}")


PASS_KINDS = (
    "eye",
    "light",
    "light-mrt",
    "attenuation",
    "blur",
    "fused-light",
    "fused-eye",
    "resolve",
)


def run_breakdown(
    r: Renderer, scenes: Sequence[BenchScene], tables: Sequence[Table], opts: RunOptions
) -> list[tuple[str, int, Case, dict[str, float]]]:
    """ms per pass kind (median over the orbit) of every case at each table's largest slice
    count, each pass bracketed by glFinish (:attr:`Renderer.profile`)."""
    out = []
    r.profile = True
    try:
        for scene in scenes:
            views = orbit(scene.camera, opts.frames)
            for table in tables:
                n = max(table.slices)
                for case in table.cases:
                    render_case(r, scene, case, n, views[0], opts)  # warm
                    runs = []
                    for view in views:
                        render_case(r, scene, case, n, view, opts)
                        runs.append(r.stats.breakdown or {})
                    kinds = {k for run in runs for k in run}
                    med = {k: float(np.median([run.get(k, 0.0) for run in runs])) for k in kinds}
                    out.append((scene.name, n, case, med))
    finally:
        r.profile = False
    return out


def breakdown_markdown(rows) -> str:
    """The per-pass breakdown as a Markdown table."""
    kinds = [k for k in PASS_KINDS if any(k in med for *_, med in rows)]
    head = ["dataset", "slices", "case", *kinds, "sum"]
    lines = [
        "## Per-pass time (ms, median over the orbit; each pass bracketed by glFinish)",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for dataset, n, case, med in rows:
        cells = [f"{med[k]:.1f}" if k in med else "" for k in kinds]
        shadows = "shadows" if case.shadows else "no shadows"
        lines.append(
            f"| {dataset} | {n} | {case.key}, {shadows} | "
            + " | ".join(cells)
            + f" | {sum(med.values()):.1f} |"
        )
    return "\n".join(lines) + "\n"
