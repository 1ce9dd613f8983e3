"""``mspp bench --table big``: volumes beyond the budget, bricked and read lazily from a zarr
store against the downsampled path (README *Lazy volumes*, *Bricks*; ALGORITHMS.md §9).

A synthetic uint8 volume (balls of a smooth profile in an empty box, a few percent of it
occupied: most bricks are empty for the transfer function) is written to a zarr store in a
temporary folder, slab by slab, then rendered two ways at the same view:

- lazy and bricked: :func:`mspp.lazy_volume` over the store, bricks of 128 streamed through a
  pool within the budget; the statistics pass (value range, block min / max) is timed apart;
- downsampled (the baseline, what the CLI does without ``--lazy``): the store read slab by slab
  and block-averaged to the budget (:func:`mspp.resample.fit`), one texture.

Per case: the GPU memory the volume holds resident after the frame (the texture, or the atlas
and brick table, from the pool's allocations), bricks drawn and skipped, the first frame's
time spent reading, converting and uploading the texture or the bricks (measured by the
executor), the first frame's time (the programs are compiled before, on a small volume of the
same kind) and the later frames' mean time. Nothing
here is a test: the quick mode (a 128^3 volume within 1 MiB) is run by the tests as a smoke
test, its numbers unchecked.
"""

from __future__ import annotations

import math
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MsppError, MsppWarning
from ..scene import TransferFunction, Volume

__all__ = ["BigRun", "run_big", "synthetic_store", "write_big_markdown"]

METHODS = ("half-angle", "mspp", "mspp-fused")
TF = TransferFunction(
    ((0, 1, 0.9, 0.8), (1, 1, 0.6, 0.3)), ((0, 0), (0.25, 0), (1, 0.5)), name="big"
)
"""Zero opacity below a quarter of the range: the empty box and the balls' rims are skipped."""

BALLS = (
    (0.3, 0.3, 0.3, 0.14),
    (0.7, 0.35, 0.6, 0.12),
    (0.4, 0.7, 0.7, 0.1),
    (0.65, 0.7, 0.25, 0.11),
)
"""Balls ``(x, y, z, radius)`` in the box's unit coordinates."""


def synthetic_store(path: Path, dims: Sequence[int], chunk: int = 64):
    """A zarr array ``dims`` (x, y, z) of uint8 balls at ``path``, written slab by slab."""
    import zarr

    nx, ny, nz = (int(d) for d in dims)
    arr = zarr.create_array(
        str(path),
        shape=(nz, ny, nx),
        chunks=(chunk,) * 3,
        dtype="u1",
        config={"write_empty_chunks": True},
    )
    y = ((np.arange(ny, dtype=np.float32) + 0.5) / ny)[:, None]
    x = ((np.arange(nx, dtype=np.float32) + 0.5) / nx)[None, :]
    for z0 in range(0, nz, chunk):
        z1 = min(nz, z0 + chunk)
        slab = np.zeros((z1 - z0, ny, nx), np.uint8)
        for k in range(z0, z1):
            z = (k + 0.5) / nz
            plane = np.zeros((ny, nx), np.float32)
            for bx, by, bz, r in BALLS:
                if abs(z - bz) >= r:
                    continue
                d2 = (x - bx) ** 2 + (y - by) ** 2 + (z - bz) ** 2
                np.maximum(plane, 1 - d2 / r**2, out=plane)
            slab[k - z0] = np.clip(plane * 250, 0, 250).astype(np.uint8)
        arr[z0:z1] = slab
    return arr


@dataclass(frozen=True)
class BigRun:
    """One case: a method on the lazy bricked volume or on the downsampled one."""

    dims: tuple[int, int, int]
    path: str  # "bricked (lazy)" or "downsampled"
    method: str
    rendered_dims: tuple[int, int, int]
    resident_mib: float
    bricks_drawn: int
    bricks_skipped: int
    slots: int
    streamed: bool  # the pool held fewer slots than the bricks drawn: refilled within frames
    read_s: float  # the statistics pass, or the downsampling read
    read_mib: float  # the host memory that read allocated at its peak (tracemalloc)
    frame_mib: float  # the first frame's host allocations at their peak (brick reads)
    upload_ms: float  # the first frame's reading, converting and writing of volume content
    first_ms: float  # the first frame
    frame_ms: float  # the later frames' mean


def _traced(fn):
    """``fn()``'s result and the peak of what it allocated (MiB; NumPy's arrays are traced)."""
    tracemalloc.start()
    try:
        out = fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return out, peak / 2**20


def _frames(r, volume, kw, frames: int) -> tuple[float, float, float, float]:
    """The time the first frame spent making the volume resident (the executor's
    ``upload_seconds``: reading and converting the texture or the bricks, writing them), the
    first frame's time and the later frames' mean (ms), after a frame of a small volume of
    the same kind, which compiles the programs (a bricked volume's define its own)."""
    from ..lazy import LazyArray, is_lazy

    tiny = np.zeros((16, 16, 16), np.uint8)
    tiny[4:12, 4:12, 4:12] = 200
    r.render(Volume(LazyArray(tiny)) if is_lazy(volume.data) else Volume(tiny), **kw)
    before = r.executor.upload_seconds
    t0 = time.perf_counter()
    _, mib = _traced(lambda: r.render(volume, **kw))
    times = [(time.perf_counter() - t0) * 1e3]
    upload = (r.executor.upload_seconds - before) * 1e3
    for _ in range(frames - 1):
        t0 = time.perf_counter()
        r.render(volume, **kw)
        times.append((time.perf_counter() - t0) * 1e3)
    later = float(np.mean(times[1:])) if len(times) > 1 else float("nan")
    return upload, times[0], later, mib


def run_big(
    sizes: Sequence[tuple[int, int, int]],
    *,
    size: tuple[int, int] = (256, 256),
    slices: int = 256,
    frames: int = 2,
    budget_mib: int = 512,
    methods: Sequence[str] = METHODS,
    workdir: Path | None = None,
    advance: Callable[[], None] | None = None,
) -> list[BigRun]:
    """Every case of the table (see the module); ``advance`` is called after each case."""
    from ..lazy import lazy_volume
    from ..renderer import Renderer
    from ..resample import fit

    try:
        import zarr  # noqa: F401
    except ImportError:
        raise MsppError("--table big needs zarr: pip install 'mspp[zarr]'") from None
    runs = []
    kw = dict(tf=TF, window=(0, 255), slices=slices, max_volume_mib=budget_mib, light_size=size[0])
    with tempfile.TemporaryDirectory(dir=workdir, prefix="mspp-big-") as tmp:
        for dims in sizes:
            store = synthetic_store(Path(tmp) / f"{'x'.join(map(str, dims))}.zarr", dims)
            lazy = lazy_volume(store, name="synthetic")
            t0 = time.perf_counter()
            _, lazy_mib = _traced(lazy.data.stats)
            lazy_read = time.perf_counter() - t0

            def shrink(lazy=lazy):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", MsppWarning)  # the table says it
                    small = fit(lazy, None, budget_mib * 2**20, reason="the budget")
                if small is lazy:  # within the budget: the eager path reads it whole
                    small = Volume(np.asarray(lazy.data), name="synthetic")
                return small

            t0 = time.perf_counter()
            small, small_mib = _traced(shrink)
            small_read = time.perf_counter() - t0
            for method in methods:
                for path, volume, read, read_mib in (
                    ("bricked (lazy)", lazy, lazy_read, lazy_mib),
                    ("downsampled", small, small_read, small_mib),
                ):
                    with Renderer(size=size) as r:
                        case = dict(kw, method=method)
                        upload, first, frame, frame_mib = _frames(r, volume, case, frames)
                        bp = r._last.bricks
                        st = r.stats
                        drawn = 0 if bp is None else len(bp.needed)
                        count = 0 if bp is None else bp.layout.count
                        runs.append(
                            BigRun(
                                dims=tuple(dims),
                                path=path,
                                method=method,
                                rendered_dims=volume.dims,
                                resident_mib=st.volume_bytes / 2**20,
                                bricks_drawn=drawn,
                                bricks_skipped=count - drawn,
                                slots=0 if bp is None else math.prod(bp.slots),
                                streamed=bp is not None and bp.schedule is not None,
                                read_s=read,
                                read_mib=read_mib,
                                frame_mib=frame_mib,
                                upload_ms=upload,
                                first_ms=first,
                                frame_ms=frame,
                            )
                        )
                    if advance is not None:
                        advance()
            del lazy, small, store
    return runs


HEAD = (
    "| volume | path | method | rendered | GPU volume memory | bricks drawn / skipped"
    " (slots) | read s | host MiB read / frame | upload ms | first frame ms | frame ms |"
)


def rows(runs: Sequence[BigRun]) -> list[str]:
    out = [HEAD, "|" + "---|" * HEAD.count(" | ") + "---|"]
    for run in runs:
        bricks = (
            "one texture"
            if run.path == "downsampled"
            else f"{run.bricks_drawn} / {run.bricks_skipped} ({run.slots} slots"
            + (", streamed)" if run.streamed else ")")
        )
        out.append(
            f"| {' x '.join(map(str, run.dims))} | {run.path} | {run.method}"
            f" | {' x '.join(map(str, run.rendered_dims))} | {run.resident_mib:.1f} MiB"
            f" | {bricks} | {run.read_s:.1f} | {run.read_mib:.0f} / {run.frame_mib:.0f}"
            f" | {run.upload_ms:.0f} | {run.first_ms:.0f}"
            f" | {run.frame_ms:.0f} |"
        )
    return out


def write_big_markdown(path: Path, runs: Sequence[BigRun], header: dict, opts: dict) -> None:
    """The table as Markdown, with the command, date and GL renderer it came from."""
    lines = [
        f"# mspp bench --table big ({header['date']})",
        "",
        f"`{header['command']}`; {header['gl']}; mspp {header['version']}.",
        "",
        f"{opts['size'][0]}x{opts['size'][1]} image, {opts['slices']} slices,"
        f" {opts['frames']} frames per case, budget {opts['budget']} MiB. read s: the lazy"
        " volume's statistics pass, or the downsampling read; host MiB: the peak of what that"
        " read and the first frame allocated (tracemalloc: NumPy's arrays, not the GL"
        " driver's texture memory); upload ms: what the first frame"
        " spent reading, converting and writing the texture or the bricks (the executor's"
        " upload_seconds); first frame ms: that frame (the programs were compiled before, on"
        " a small volume of the same kind); frame ms: the mean of the frames after it.",
        "",
        *rows(runs),
        "",
    ]
    path.write_text("\n".join(lines))
