"""The benchmark's figure: GPU time against slice count, one line per case, log-log axes, one
panel per dataset and table, and beside each of the paper's tables a panel with its figures.

matplotlib is imported here only, with the non-interactive Agg backend, so the rest of the
benchmark runs without it.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import MsppError
from .report import BenchResult

__all__ = ["plot", "require"]


def require() -> None:
    """Raise a one-line :class:`MsppError` naming the extra when matplotlib is missing (checked
    before a run starts, not after it)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise MsppError(
            "mspp bench draws its plot with matplotlib, which is not installed:"
            " pip install 'mspp[bench]'"
        ) from None


def _pyplot():
    require()
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot(path: Path, result: BenchResult, dpi: int = 90) -> None:
    """Write the figure as a PNG.

    Parameters
    ----------
    path : pathlib.Path
        The ``.png`` to write.
    result : BenchResult
        The measurements.
    dpi : int
        Resolution; the default keeps the file well under 200 KB.
    """
    plt = _pyplot()
    from matplotlib import ticker

    panels = [(s.name, t) for s in result.scenes for t in result.tables]
    columns = 2 if any(t.paper for _, t in panels) else 1
    fig, axes = plt.subplots(
        len(panels), columns, figsize=(5.2 * columns, 3.6 * len(panels)), squeeze=False
    )
    for row, (dataset, table) in enumerate(panels):
        ax = axes[row][0]
        drawn_any = False
        for c in table.cases:
            cells = [result.cell(dataset, table.key, c.label, n) for n in table.slices]
            xs = [n for n, m in zip(table.slices, cells, strict=True) if m and m.gpu.count]
            ms = [m for m in cells if m and m.gpu.count]
            if not ms:
                continue
            drawn_any = True
            med = [m.gpu.median for m in ms]
            err = [[m.gpu.median - m.gpu.p25 for m in ms], [m.gpu.p75 - m.gpu.median for m in ms]]
            ax.errorbar(xs, med, yerr=err, marker="o", ms=3, capsize=2, label=f"{c.label}: {c.key}")
        if not drawn_any:
            ax.set_axis_off()
        ax.set_title(f"{dataset}, {table.title}\n({result.gl.split(' / ')[0]})", fontsize=9)
        if columns == 2:
            pax = axes[row][1]
            drawn = False
            paper = table.paper or {}
            for c in table.cases:
                points = [
                    (n, v)
                    for n, v in zip(table.slices, paper.get(c.label, ()), strict=False)
                    if not math.isnan(v)
                ]
                if points:
                    pax.plot(*zip(*points, strict=True), marker="s", ms=3, ls="--", label=c.label)
                    drawn = True
            if drawn:
                pax.set_title(f"paper, {table.title} (Engine, its GPU)", fontsize=9)
            else:
                pax.set_axis_off()
        for a in axes[row]:
            if not a.axison:
                continue
            a.set_xscale("log", base=2)
            a.set_yscale("log")
            a.yaxis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            a.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            a.yaxis.set_minor_formatter(ticker.NullFormatter())
            a.set_xticks(list(table.slices), [str(n) for n in table.slices])
            a.set_xlabel("slices", fontsize=8)
            a.set_ylabel("GPU time per frame (ms)", fontsize=8)
            a.tick_params(labelsize=7)
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
