"""What ``mspp info`` reports about a volume: format, dims, dtype, spacing, value range,
NaN/Inf counts, how it reaches the GPU, a text histogram, a suggested window; and the histogram
as a PNG (matplotlib, optional).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from .bricks import choose_layout, pool_capacity
from .errors import InputError, MsppWarning
from .gpu.specs import Capabilities, TextureSpec
from .gpu.upload import plan_upload
from .output import atomic_output
from .scene import Volume, value_histogram

BAR = 40
SLAB_VOXELS = 1 << 20
"""Voxels looked at a time: the float64 / index temporaries of a slab stay at 8 MiB."""


def _slab(data: np.ndarray) -> int:
    """Slices a slab of at most :data:`SLAB_VOXELS` holds (one at least)."""
    return max(1, SLAB_VOXELS // max(1, data.shape[1] * data.shape[2]))


def nonfinite_counts(volume: Volume) -> tuple[int, int]:
    """``(NaN count, Inf count)`` of the data (0, 0 for integer types)."""
    data = volume.data
    if data.dtype.kind != "f":
        return 0, 0
    if hasattr(data, "stats"):  # a lazy array: from its one pass
        return data.stats().nan, data.stats().inf
    nan = inf = 0
    step = _slab(data)
    for k in range(0, data.shape[0], step):  # slabs: no full-size temporary
        slab = np.asarray(data[k : k + step])
        nan += int(np.count_nonzero(np.isnan(slab)))
        inf += int(np.count_nonzero(np.isinf(slab)))
    return nan, inf


def histogram(volume: Volume, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Counts and bin edges of the finite values over the value range."""
    lo, hi = volume.value_range
    if not hi > lo:
        lo, hi = volume.effective_window
    counts = np.zeros(bins, dtype=np.int64)
    data = volume.data
    step = _slab(data)
    # a lazy array: read in whole chunks along z, looked at a few planes at a time
    slabs = (s for _, _, s in data.slabs()) if hasattr(data, "slabs") else (data,)
    pieces = (np.asarray(s[k : k + step]) for s in slabs for k in range(0, s.shape[0], step))
    for piece in pieces:
        c, edges = value_histogram(piece, lo, hi, bins)
        counts += c
    return counts, edges


def text_histogram(counts: np.ndarray, edges: np.ndarray) -> list[str]:
    """Rows ``lo .. hi  ####  count``, bar lengths on a log scale (background peaks dwarf the
    rest on a linear one)."""
    top = math.log10(max(int(counts.max()), 1) + 1)
    width = max(len(f"{e:g}") for e in edges)
    rows = []
    for i, c in enumerate(counts):
        n = 0 if c == 0 else max(1, round(BAR * math.log10(int(c) + 1) / top))
        rows.append(f"  {edges[i]:>{width}g} .. {edges[i + 1]:>{width}g}  {'#' * n:<{BAR}}  {c}")
    return rows


def describe(
    volume: Volume, label: str, bins: int = 16, brick_size="auto", budget_mib: int | None = None
) -> str:
    """The ``mspp info`` report as text (``brick_size``: as ``--brick-size``, for the line
    that says how the volume is bricked on a GPU with llvmpipe's 3-D texture size;
    ``budget_mib``: as ``--max-memory``, the renderer's default when None, for the brick
    slots resident under it)."""
    v = volume
    lo, hi = v.value_range
    nx, ny, nz = v.dims
    ex, ey, ez = v.extents
    nan, inf = nonfinite_counts(v)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MsppWarning)  # the plan's description says it all
        plan = plan_upload(v, build=False)
    rows = [
        ("file", label),
        ("format", v.meta.get("format", "?")),
        *((k, val) for k, val in v.meta.items() if k != "format"),
        ("dims (x, y, z)", f"{nx} x {ny} x {nz}"),
        ("dtype", str(v.data.dtype)),
        ("spacing", ", ".join(f"{s:g}" for s in v.spacing)),
        ("box extents", f"{ex:.3f}, {ey:.3f}, {ez:.3f}"),
        ("value range", f"{lo:g} .. {hi:g}" + (" (constant)" if lo == hi else "")),
        ("NaN / Inf voxels", f"{nan} / {inf}" + (" (masked when rendered)" if nan + inf else "")),
        ("GPU texture", plan.description),
        ("bricks", _bricking(v, plan, brick_size, budget_mib)),
        (
            "suggested window",
            "{:g},{:g}".format(*v.suggested_window())
            + (" (ct-bone: the data look like CT in HU)" if v.looks_like_hu() else ""),
        ),
        ("memory", f"{v.data.nbytes / 2**20:.1f} MiB"),
    ]
    if not v.has_finite_values:
        rows[rows.index(("value range", f"{lo:g} .. {hi:g}"))] = (
            "value range",
            "none: every voxel is NaN or Inf (nothing to draw)",
        )
        rows = [r for r in rows if r[0] != "suggested window"]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {val}" for k, val in rows]
    if not v.has_finite_values:
        return "\n".join(lines)
    counts, edges = histogram(v, bins)
    lines.append("histogram (log scale)")
    lines.extend(text_histogram(counts, edges))
    return "\n".join(lines)


def _bricking(volume: Volume, plan, brick_size, budget_mib: int | None = None) -> str:
    """How the renderer bricks the volume: the layout :func:`choose_layout` gives for the
    budget (a lazy volume always bricked), and the slots the budget holds (as the planner's
    pool: the budget less the brick table)."""
    from .lazy import is_lazy
    from .scene import RenderSettings

    limit = Capabilities().max_3d_texture_size
    per = TextureSpec("volume", (1, 1, 1), plan.components, plan.dtype).nbytes
    mib = RenderSettings.max_volume_mib if budget_mib is None else budget_mib
    budget = mib * 2**20
    lazy = is_lazy(volume.data)
    layout = choose_layout(volume.dims, per, limit, budget, brick_size, lazy=lazy)
    if layout is None:
        return f"none: one texture (within the 3-D texture size {limit} and {mib} MiB)"
    table = TextureSpec("volume", layout.grid, 4, "f4").nbytes
    slots = pool_capacity(layout, per, budget - table)
    pool = (
        f"the {mib} MiB budget holds all"
        if slots >= layout.count
        else f"the {mib} MiB budget holds {slots} resident (the rest stream through them)"
    )
    read = "; each read from its chunks when drawn" if lazy else ""
    return f"{layout.describe(per)}; {pool}{read} (3-D texture size {limit})"


def histogram_png(volume: Volume, path: Path, bins: int = 128) -> None:
    """Plot the histogram (log counts) with the suggested window marked, to ``path``."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError(
            "--histogram needs matplotlib: pip install 'mspp[plot]' (or matplotlib)"
        ) from None
    counts, edges = histogram(volume, bins)
    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=100)
    try:
        ax.stairs(counts, edges, fill=True, color="0.35")
        ax.set_yscale("log")
        wlo, whi = volume.suggested_window()
        ax.axvspan(wlo, whi, color="tab:orange", alpha=0.15, label="suggested window")
        ax.set_xlabel(f"value ({volume.data.dtype})")
        ax.set_ylabel("voxels")
        ax.set_title(volume.name)
        ax.legend(loc="upper right")
        fig.tight_layout()
        with atomic_output(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
