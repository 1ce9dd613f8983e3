"""Benchmark reports: a Markdown file laid out like the paper's tables (rows = cases, columns =
slice counts), a CSV with one row per measurement, and the ratios the paper's claims rest on
(half-angle / MSPP, shadowed / unshadowed) next to the paper's own.

The plot is in :mod:`mspp.bench.plot`; this module needs nothing beyond the standard library.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

from .cases import PAPER_TABLES, Table
from .runner import Measurement, RunOptions, Summary

if TYPE_CHECKING:
    from .overhead import OverheadRun, Threading

__all__ = [
    "CSV_COLUMNS",
    "OVERHEAD_COLUMNS",
    "BenchResult",
    "OverheadResult",
    "PeerResult",
    "SceneInfo",
    "read_csv",
    "shadow_ratios",
    "speedups",
    "write_csv",
    "write_markdown",
    "write_overhead_csv",
    "write_overhead_markdown",
]


@dataclass(frozen=True)
class SceneInfo:
    """What the header says about a dataset."""

    name: str
    source: str
    dims: tuple[int, int, int]
    window: tuple[float, float]
    tf: str
    camera: str


@dataclass
class PeerResult:
    """A peer renderer's section: its measurements next to mspp's, measured in the same run."""

    name: str
    title: str
    gl: str
    measurements: list[Measurement]
    notes: list[str] = field(default_factory=list)
    images: list[Path] = field(default_factory=list)
    release: Callable[[], None] | None = field(default=None, repr=False)
    """Frees the peer's renderer; called once mspp is done with its own context (releasing VTK's
    EGL window terminates the EGL display it shares with mspp's context)."""


@dataclass
class BenchResult:
    """Everything a report is written from."""

    command: str
    date: str
    gl: str
    version: str
    options: RunOptions
    scenes: list[SceneInfo]
    tables: list[Table]
    measurements: list[Measurement]
    peers: list[PeerResult] = field(default_factory=list)

    def cell(self, dataset: str, table: str, label: str, slices: int) -> Measurement | None:
        """The measurement of one table cell."""
        for m in self.measurements:
            if (m.dataset, m.table, m.label, m.slices) == (dataset, table, label, slices):
                return m
        return None


# -- ratios ----------------------------------------------------------------------------------


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 and not math.isnan(a) and not math.isnan(b) else float("nan")


def speedups(
    result: BenchResult, dataset: str, table: Table
) -> list[tuple[str, list[float], list[float]]]:
    """Half-angle time over each MSPP case's, per slice count: ``(row, measured, paper)``.

    Only for tables with a shadowed (or unshadowed) half-angle case and MSPP cases; ``paper``
    holds NaN where the paper has no figure.
    """
    base = table.case("half-angle")
    if base is None:
        return []
    rows = []
    for c in table.cases:
        if c.method != "mspp":
            continue
        measured, paper = [], []
        for i, n in enumerate(table.slices):
            a = result.cell(dataset, table.key, base.label, n)
            b = result.cell(dataset, table.key, c.label, n)
            measured.append(_ratio(a.gpu.median, b.gpu.median) if a and b else float("nan"))
            p = table.paper or {}
            paper.append(
                _ratio(p[base.label][i], p[c.label][i])
                if base.label in p and c.label in p
                else float("nan")
            )
        name = f"{base.label} / {c.label}: half-angle / MSPP n={c.slices_per_pass}"
        rows.append((name, measured, paper))
    return rows


def shadow_ratios(
    result: BenchResult, dataset: str
) -> tuple[list[int], list[tuple[str, list[float], list[float]]]]:
    """Shadowed over unshadowed GPU time for every method measured both ways in this run.

    Returns the slice counts and rows ``(name, measured, paper)``; the paper's ratios come
    from its Table 2 over its Table 1 (half-angle: A / B; MSPP n=4: D / C).
    """
    ms = [
        m
        for m in result.measurements
        if m.dataset == dataset and m.renderer == "mspp" and m.light_divisor == 1
    ]
    on = {(m.method, m.slices_per_pass, m.slices): m for m in ms if m.shadows}
    off = {(m.method, m.slices_per_pass, m.slices): m for m in ms if not m.shadows}
    both = sorted(set(on) & set(off))
    slices = sorted({k[2] for k in both})
    t1, t2 = PAPER_TABLES["1"], PAPER_TABLES["2"]
    paper_labels = {("half-angle", 1): ("A", "B"), ("mspp", 4): ("D", "C")}
    rows = []
    for method, n in dict.fromkeys((k[0], k[1]) for k in both):
        name = "half-angle" if method == "half-angle" else f"MSPP n={n}"
        measured, paper = [], []
        for s in slices:
            k = (method, n, s)
            measured.append(
                _ratio(on[k].gpu.median, off[k].gpu.median) if k in on and k in off else math.nan
            )
            labels = paper_labels.get((method, n))
            if labels and s in t1.slices and s in t2.slices:
                paper.append(
                    _ratio(
                        t2.paper[labels[0]][t2.slices.index(s)],
                        t1.paper[labels[1]][t1.slices.index(s)],
                    )
                )
            else:
                paper.append(math.nan)
        rows.append((name, measured, paper))
    return slices, rows


# -- Markdown --------------------------------------------------------------------------------


def _ms(x: float) -> str:
    if math.isnan(x):
        return "-"
    return f"{x:.2f}" if x < 10 else f"{x:.1f}" if x < 1000 else f"{x:.0f}"


def _x(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.2f}"


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|",
    ]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _grid(result: BenchResult, dataset: str, table: Table, fmt) -> list[str]:
    rows = []
    for c in table.cases:
        cells = []
        for n in table.slices:
            m = result.cell(dataset, table.key, c.label, n)
            cells.append(fmt(m) if m else "-")
        rows.append([c.label, *cells])
    return _table(["Case", *map(str, table.slices)], rows)


def _legend(table: Table) -> str:
    return "; ".join(f"{c.label}: {c.description}" for c in table.cases) + "."


def sampling(o: RunOptions) -> str:
    """How the slices sample the transfer function, as a report's header says it."""
    return "pre-integrated slabs" if o.preintegrate else "point-sampled slices (the paper's)"


def _header(result: BenchResult) -> list[str]:
    o = result.options
    lines = [
        "# mspp bench",
        "",
        f"- command: `{result.command}`",
        f"- date: {result.date}",
        f"- renderer: {result.gl}",
        f"- mspp {result.version}; image {o.size[0]}x{o.size[1]}, light buffer"
        f" {o.light_size}x{o.light_size}, {o.precision} buffers, {sampling(o)}",
        f"- {o.frames} timed frames per case over an orbit of azimuths (360/{o.frames} degrees"
        f" apart) after {o.warmup} warm-up frame(s) per case; cases interleaved frame by frame",
        "- GPU time: a timer query (GL_TIME_ELAPSED) around the frame's passes; wall time: the"
        " frame's CPU time, read-back included; median over the timed frames",
    ]
    for s in result.scenes:
        lines.append(
            f"- dataset {s.name}: `{s.source}`, {s.dims[0]}x{s.dims[1]}x{s.dims[2]}, value"
            f" window {s.window[0]:g}..{s.window[1]:g}, transfer function {s.tf}, {s.camera}"
        )
    return lines


def _section(result: BenchResult, dataset: str, table: Table) -> list[str]:
    frames = result.options.frames
    out = ["", f"## {dataset}: {table.title}", ""]
    out += [f"GPU time per frame, median of {frames} frames (ms):", ""]
    out += _grid(result, dataset, table, lambda m: _ms(m.gpu.median))
    out += ["", _legend(table), ""]
    out += ["Spread of the GPU time, interquartile range p25-p75 (ms):", ""]
    out += _grid(result, dataset, table, lambda m: f"{_ms(m.gpu.p25)}-{_ms(m.gpu.p75)}")
    out += ["", "Wall time per frame, median (ms), and its range min-max:", ""]
    out += _grid(
        result,
        dataset,
        table,
        lambda m: f"{_ms(m.wall.median)} ({_ms(m.wall.min)}-{_ms(m.wall.max)})",
    )
    out += ["", "Passes / draw calls / render-target switches per frame:", ""]
    out += _grid(
        result, dataset, table, lambda m: f"{m.passes} / {m.draw_calls} / {m.target_switches}"
    )
    out += ["", "GPU memory of the buffers (eye, light and attenuation, resolve target):", ""]
    first = table.slices[-1]
    rows = []
    for c in table.cases:
        m = result.cell(dataset, table.key, c.label, first)
        rows.append([c.label, f"{m.buffer_bytes / 2**20:.2f} MiB" if m else "-"])
    out += _table(["Case", "buffers"], rows)
    if table.paper:
        out += ["", "The paper's figures (ms on its GPU), for comparison:", ""]
        rows = [[c.label, *map(_ms, table.paper.get(c.label, ()))] for c in table.cases]
        out += _table(["Case", *map(str, table.slices)], rows)
    ups = speedups(result, dataset, table)
    if ups:
        out += ["", "Speed-up, half-angle GPU time / MSPP GPU time: measured (paper):", ""]
        rows = [
            [name, *(f"{_x(a)} ({_x(b)})" for a, b in zip(m, p, strict=True))] for name, m, p in ups
        ]
        out += _table(["Ratio", *map(str, table.slices)], rows)
    return out


def _find(ms: Sequence[Measurement], label: str, n: int, shadows: bool) -> Measurement | None:
    return next((m for m in ms if (m.label, m.slices, m.shadows) == (label, n, shadows)), None)


def _renderer(ms: Sequence[Measurement], label: str) -> str:
    return next(m.renderer for m in ms if m.label == label)


def _peer_section(result: BenchResult, peer: PeerResult) -> list[str]:
    out = ["", f"## {peer.title}", "", f"- {peer.name} renderer: {peer.gl}"]
    out += [f"- {note}" for note in peer.notes]
    for dataset in dict.fromkeys(m.dataset for m in peer.measurements):
        ms = [m for m in peer.measurements if m.dataset == dataset]
        both = any(m.shadows for m in ms)  # a peer without shadows: one mode, shadows off
        modes = (False, True) if both else (False,)
        what = "shadows off and on" if both else "no shadows"
        out += ["", f"{dataset}: median GPU time (ms) and wall time (ms), {what}:", ""]
        rows = []
        keys = list(dict.fromkeys((m.label, m.slices) for m in ms))
        for label, n in keys:
            found = [_find(ms, label, n, shadows) for shadows in modes]
            gpu = [m.gpu.median if m else math.nan for m in found]
            wall = [m.wall.median if m else math.nan for m in found]
            ratio = [_x(_ratio(gpu[1], gpu[0]))] if both else []
            rows.append([label, str(n), *map(_ms, gpu), *ratio, *map(_ms, wall)])
        if both:
            head = ["Renderer", "N", "GPU off", "GPU on", "on / off", "wall off", "wall on"]
        else:
            head = ["Renderer", "N", "GPU", "wall"]
        out += _table(head, rows)
        mine = [(label, n) for label, n in keys if _renderer(ms, label) != peer.name]
        theirs = [(label, n) for label, n in keys if _renderer(ms, label) == peer.name]
        if mine and theirs:
            out += ["", f"{peer.name} GPU time / mspp GPU time (above 1: mspp is faster):", ""]
            rows = []
            for peer_label, peer_n in theirs:
                for label, n in mine:
                    if n != peer_n:
                        continue
                    cells = [f"{peer_label} / {label}", str(n)]
                    for shadows in modes:
                        a = _find(ms, peer_label, n, shadows)
                        b = _find(ms, label, n, shadows)
                        cells.append(_x(_ratio(a.gpu.median, b.gpu.median)) if a and b else "-")
                    rows.append(cells)
            head = ["Ratio", "N", "shadows off", "shadows on"] if both else ["Ratio", "N", "GPU"]
            out += _table(head, rows)
    for image in peer.images:
        out += ["", f"![{peer.name} and mspp side by side]({image.name})"]
    return out


def write_markdown(path: Path, result: BenchResult) -> None:
    """Write the report; see the module docstring."""
    lines = _header(result)
    datasets = [s.name for s in result.scenes]
    for d in datasets:
        for t in result.tables:
            lines += _section(result, d, t)
        slices, rows = shadow_ratios(result, d)
        if rows:
            lines += ["", f"## {d}: shadowed / unshadowed GPU time: measured (paper)", ""]
            cells = [
                [name, *(f"{_x(a)} ({_x(b)})" for a, b in zip(m, p, strict=True))]
                for name, m, p in rows
            ]
            lines += _table(["Method", *map(str, slices)], cells)
    for peer in result.peers:
        lines += _peer_section(result, peer)
    Path(path).write_text("\n".join(lines) + "\n")


# -- CSV -------------------------------------------------------------------------------------

CSV_COLUMNS = (
    "dataset",
    "table",
    "label",
    "description",
    "renderer",
    "method",
    "slices_per_pass",
    "shadows",
    "slices",
    "width",
    "height",
    "light_size",
    "frames",
    "gpu_ms_median",
    "gpu_ms_p25",
    "gpu_ms_p75",
    "gpu_ms_min",
    "gpu_ms_max",
    "wall_ms_median",
    "wall_ms_p25",
    "wall_ms_p75",
    "wall_ms_min",
    "wall_ms_max",
    "passes",
    "target_switches",
    "draw_calls",
    "buffer_bytes",
    "paper_ms",
    "gl",
)
"""Columns of the CSV, in order."""


def _csv_row(result: BenchResult, m: Measurement, gl: str) -> dict:
    o = result.options
    paper = math.nan
    table = next((t for t in result.tables if t.key == m.table), None)
    if table is not None and table.paper and m.label in table.paper and m.slices in table.slices:
        paper = table.paper[m.label][table.slices.index(m.slices)]
    row = {
        "dataset": m.dataset,
        "table": m.table,
        "label": m.label,
        "description": m.description,
        "renderer": m.renderer,
        "method": m.method,
        "slices_per_pass": m.slices_per_pass,
        "shadows": int(m.shadows),
        "slices": m.slices,
        "width": o.size[0],
        "height": o.size[1],
        "light_size": max(o.light_size // m.light_divisor, 1),
        "frames": m.gpu.count,
        "passes": "" if m.passes is None else m.passes,
        "target_switches": "" if m.target_switches is None else m.target_switches,
        "draw_calls": "" if m.draw_calls is None else m.draw_calls,
        "buffer_bytes": "" if m.buffer_bytes is None else m.buffer_bytes,
        "paper_ms": "" if math.isnan(paper) else paper,
        "gl": gl,
    }
    for kind, s in (("gpu", m.gpu), ("wall", m.wall)):
        for stat in ("median", "p25", "p75", "min", "max"):
            v = getattr(s, stat)
            row[f"{kind}_ms_{stat}"] = "" if math.isnan(v) else f"{v:.4f}"
    return row


def write_csv(path: Path, result: BenchResult) -> None:
    """One row per measurement (tables first, then peers), columns :data:`CSV_COLUMNS`."""
    with Path(path).open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for m in result.measurements:
            w.writerow(_csv_row(result, m, result.gl))
        for peer in result.peers:
            for m in peer.measurements:
                w.writerow(_csv_row(result, m, peer.gl if m.renderer == peer.name else result.gl))


def read_csv(path: Path, columns: Sequence[str] = CSV_COLUMNS) -> list[dict[str, str]]:
    """The rows of a CSV written by :func:`write_csv` (or, with ``columns`` =
    :data:`OVERHEAD_COLUMNS`, :func:`write_overhead_csv`); checks the columns."""
    with Path(path).open(newline="") as f:
        r = csv.DictReader(f)
        if tuple(r.fieldnames or ()) != tuple(columns):
            raise ValueError(f"{path} is not an mspp bench CSV (columns {r.fieldnames})")
        return list(r)


# -- the overhead table ----------------------------------------------------------------------


@dataclass
class OverheadResult:
    """Everything the overhead report is written from (:mod:`mspp.bench.overhead`)."""

    command: str
    date: str
    gl: str
    version: str
    options: RunOptions
    threading: Threading
    scenes: list[SceneInfo]
    runs: list[OverheadRun]


OVERHEAD_COLUMNS = (
    "dataset",
    "slices",
    "label",
    "description",
    "method",
    "slices_per_pass",
    "shadows",
    "width",
    "height",
    "light_size",
    "frames",
    "passes",
    "draw_calls",
    "us_per_frame_median",
    "us_per_frame_p25",
    "us_per_frame_p75",
    "us_per_frame_min",
    "us_per_frame_max",
    "us_per_pass",
    "ratio_to_floor",
    "plan_ms_median",
    "submit_ms_median",
    "lp_num_threads_0",
    "gl",
)
"""Columns of the overhead CSV; the floor is the row labelled ``floor`` (its frame columns are
per floor frame of ``passes`` passes)."""

FLOOR_DESCRIPTION = (
    "raw moderngl floor: per pass bind one of two framebuffers (alternating), bind the other's"
    " texture, set a uniform, draw a full-screen triangle"
)


def _median_ms(values: Sequence[float]) -> float:
    return Summary.of(values).median if values else math.nan


def _overhead_rows(result: OverheadResult) -> list[dict]:
    o = result.options
    single = result.threading.single
    common = {
        "width": o.size[0],
        "height": o.size[1],
        "lp_num_threads_0": "" if single is None else int(single),
        "gl": result.gl,
    }
    rows = []
    for run in result.runs:
        for t in run.cases:
            c = t.case
            rows.append(
                {
                    "dataset": run.dataset,
                    "slices": run.slices,
                    "label": c.label,
                    "description": c.description,
                    "method": c.method,
                    "slices_per_pass": c.slices_per_pass,
                    "shadows": int(c.shadows),
                    "light_size": max(o.light_size // c.light_divisor, 1),
                    "frames": t.frame.count,
                    "passes": t.passes,
                    "draw_calls": t.draw_calls,
                    **_summary_cells("us_per_frame", t.frame),
                    "us_per_pass": f"{t.us_per_pass:.4f}",
                    "ratio_to_floor": f"{run.ratio_to_floor(t):.4f}",
                    "plan_ms_median": _cell(_median_ms(t.plan_ms)),
                    "submit_ms_median": _cell(_median_ms(t.submit_ms)),
                    **common,
                }
            )
        frame = Summary.of([us * run.floor_passes for us in run.floor_us])
        rows.append(
            {
                "dataset": run.dataset,
                "slices": run.slices,
                "label": "floor",
                "description": FLOOR_DESCRIPTION,
                "method": "moderngl",
                "slices_per_pass": "",
                "shadows": "",
                "light_size": "",
                "frames": run.floor.count,
                "passes": run.floor_passes,
                "draw_calls": run.floor_passes,
                **_summary_cells("us_per_frame", frame),
                "us_per_pass": f"{run.floor.median:.4f}",
                "ratio_to_floor": "1.0000",
                "plan_ms_median": "",
                "submit_ms_median": "",
                **common,
            }
        )
    return rows


def _cell(v: float) -> str:
    return "" if math.isnan(v) else f"{v:.4f}"


def _summary_cells(prefix: str, s: Summary) -> dict[str, str]:
    return {f"{prefix}_{k}": _cell(getattr(s, k)) for k in ("median", "p25", "p75", "min", "max")}


def write_overhead_csv(path: Path, result: OverheadResult) -> None:
    """One row per case and slice count, then the floor's, columns :data:`OVERHEAD_COLUMNS`."""
    with Path(path).open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=OVERHEAD_COLUMNS)
        w.writeheader()
        w.writerows(_overhead_rows(result))


def _plain_ms(x: float) -> str:
    return "" if math.isnan(x) else f"{x:.3f}"


def _us(x: float) -> str:
    if math.isnan(x):
        return ""
    return f"{x:.2f}" if x < 100 else f"{x:.0f}"


def overhead_grid(run: OverheadRun, short: bool = False) -> tuple[list[str], list[list[str]]]:
    """The table of one run: header and rows (the cases, then the floor); ``short`` names the
    cases by key (a terminal's width)."""
    head = ["Case", "", "passes", "µs / frame", "p25-p75", "µs / pass", "x floor"]
    head += ["plan ms", "submit ms"]
    rows = []
    for t in run.cases:
        f = t.frame
        rows.append(
            [
                t.case.label,
                (t.case.key if short else t.case.description)
                + ("" if t.case.shadows else ", no shadows"),
                str(t.passes),
                _us(f.median),
                f"{_us(f.p25)}-{_us(f.p75)}",
                _us(t.us_per_pass),
                _x(run.ratio_to_floor(t)),
                _plain_ms(_median_ms(t.plan_ms)),
                _plain_ms(_median_ms(t.submit_ms)),
            ]
        )
    fl, k = run.floor, run.floor_passes
    frame = f"{_us(fl.p25 * k)}-{_us(fl.p75 * k)}"
    rows.append(["floor", "moderngl" if short else "raw moderngl passes", str(k)])
    rows[-1] += [_us(fl.median * k), frame]
    rows[-1] += [_us(fl.median), "1.00", "", ""]
    return head, rows


def fused_ratio_lines(run: OverheadRun) -> list[str]:
    """Each fused case's frame over view-aligned's (issue target: at most 2)."""
    lines = []
    for t in run.cases:
        if t.case.method != "mspp-fused":
            continue
        ratio = run.frame_ratio("mspp-fused", t.case.slices_per_pass, "view-aligned")
        if ratio is not None:
            lines.append(
                f"fused MSPP n={t.case.slices_per_pass} frame / view-aligned frame:"
                f" {ratio:.2f} (target: at most 2)"
            )
    return lines


def write_overhead_markdown(path: Path, result: OverheadResult) -> None:
    """The overhead report: header, then per dataset and slice count the table and ratios."""
    o = result.options
    floor_passes = result.runs[0].floor_passes if result.runs else "-"
    lines = [
        "# mspp bench: CPU cost per pass",
        "",
        f"- command: `{result.command}`",
        f"- date: {result.date}",
        f"- GL renderer: {result.gl}",
        f"- {result.threading.describe()}",
        f"- mspp {result.version}; image {o.size[0]}x{o.size[1]}, light buffer"
        f" {o.light_size}x{o.light_size}, {o.precision} buffers, {sampling(o)}; shadowed"
        " methods with shadows"
        " on, view-aligned without",
        f"- {o.frames} timed rounds after {o.warmup} warm-up round(s); a round is one frame of"
        f" every case (the round's view of the orbit, views 360/{o.frames} degrees apart) and"
        f" then one floor frame of {floor_passes} passes, so the floor is interleaved with the"
        " cases",
        "- µs / frame: wall time of the whole `Renderer.render()` call, median over the frames:"
        " planning, GL commands, what the GPU does (next to nothing at this size) and the"
        " read-back of the image, all included; µs / pass: that over the frame's passes (so"
        " it carries the frame's fixed costs too); x floor: µs / pass over the floor's",
        "- plan ms / submit ms: the renderer's `FrameStats.plan_ms` (building the frame plan) and"
        " `submit_ms` (issuing GL commands), medians, where it reports them (blank: it does not)",
        f"- floor: {FLOOR_DESCRIPTION}; the read-back of its last target ends each floor frame",
    ]
    for s in result.scenes:
        lines.append(
            f"- dataset {s.name}: `{s.source}`, {s.dims[0]}x{s.dims[1]}x{s.dims[2]}, value"
            f" window {s.window[0]:g}..{s.window[1]:g}, transfer function {s.tf}, {s.camera}"
        )
    for run in result.runs:
        lines += ["", f"## {run.dataset}, {run.slices} slices", ""]
        head, rows = overhead_grid(run)
        lines += _table(head, rows)
        ratios = fused_ratio_lines(run)
        if ratios:
            lines += ["", *ratios]
    Path(path).write_text("\n".join(lines) + "\n")
