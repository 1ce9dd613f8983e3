"""The ``mspp bench`` subcommand: options, defaults, the run with a progress bar, and outputs.

It reuses the shared CLI pieces of :mod:`mspp.cli`: the image options, the view options (transfer
function, window, camera, light) and :func:`~mspp.options.view_from_args`, the one-line errors and
the value parsers, so ``bench`` and ``render`` take those flags with the same meaning.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
from contextlib import ExitStack, contextmanager
from datetime import UTC, datetime
from pathlib import Path

from .. import __version__
from ..options import (
    add_image_arguments,
    add_setting,
    add_settings,
    settings_from_args,
    add_view_arguments,
    positive_int,
    setting_type,
    view_from_args,
)
from ..errors import MsppError
from ..io import load
from ..methods import METHODS
from ..renderer import Renderer
from ..scene import PRESETS, RenderSettings
from ..settings import AUTO, specs
from .cases import DEFAULT_SLICES, Table, custom_table, paper_table
from .overhead import LP_ENV, NOOP_ENV, check_threading, prefer_single_thread, run_overhead
from .peers import PEERS, load_peer
from .plot import plot
from .plot import require as plot_require
from .report import (
    BenchResult,
    OverheadResult,
    SceneInfo,
    fused_ratio_lines,
    overhead_grid,
    write_csv,
    write_markdown,
    write_overhead_csv,
    write_overhead_markdown,
)
from .runner import (
    breakdown_markdown,
    run_breakdown,
    BenchScene,
    RunOptions,
    check_cases,
    render_count,
    run_tables,
)

__all__ = [
    "OVERHEAD",
    "OVERHEAD_QUICK",
    "QUICK",
    "add_bench_parser",
    "cmd_bench",
    "default_dataset",
]

QUICK = {"size": (64, 64), "light_size": 64, "slices": (16, 32), "frames": 2, "warmup": 1}
"""``--quick``: both tables' cases at two small slice counts and a tiny image (a smoke test)."""

FULL = {"size": (512, 512), "light_size": 512, "frames": 8, "warmup": 2}
"""Defaults of a full run (slice counts: the table's, or :data:`DEFAULT_SLICES`)."""

# the ranges of --slices and --slices-per-pass: numbers (a table's columns and cases)
SETTINGS = {k: dataclasses.replace(v, auto=False) for k, v in specs(RenderSettings).items()}

OVERHEAD = {"size": (8, 8), "light_size": 8, "frames": 32, "warmup": 4}
"""Defaults of ``--table overhead`` (slice counts: the table's, 512)."""

PARALLEL = {"size": (256, 256), "light_size": 256, "frames": 64, "warmup": 2}
"""Defaults of ``--table parallel``: a 64-frame orbit at 256x256."""

PARALLEL_QUICK = {"size": (64, 64), "light_size": 64, "frames": 8, "warmup": 1}

MPI_FRAMES = 4
"""``--table parallel``: timed sort-last frames per method and count of ranks (at most)."""
MPI_METHODS = ("half-angle", "mspp", "mspp-fused")
MPI_METHODS_QUICK = ("mspp-fused",)

ORBIT = {"size": (512, 512), "light_size": 512, "slices": 512, "frames": 36, "warmup": 1}
"""Defaults of ``--table orbit``: 36 frames at 512x512, 512 slices."""

ORBIT_QUICK = {"size": (64, 64), "light_size": 64, "slices": 32, "frames": 4, "warmup": 1}

SERIES = {"size": (256, 256), "light_size": 256, "frames": 8, "warmup": 1, "side": 512}
"""Defaults of ``--table series``: 256x256, fused n = 16 at 256 slices, a 512^3 synthetic."""

SERIES_QUICK = {"size": (64, 64), "light_size": 64, "frames": 2, "warmup": 1, "side": 40}

OVERHEAD_QUICK = {"size": (8, 8), "light_size": 8, "slices": (40,), "frames": 2, "warmup": 1}
"""``--table overhead --quick``: 40 slices, so that the last group of every multi-slice case is
a partial one."""


def default_dataset() -> Path:
    """Engine from the shared datasets beside the checkout (``../shared/datasets/engine.nrrd``).

    Raises
    ------
    MsppError
        When it is not there, with a one-line hint.
    """
    checkout = Path(__file__).resolve().parents[3]  # src/mspp/bench/cli.py
    candidates = [checkout.parent / "shared" / "datasets" / "engine.nrrd"]
    here = Path.cwd().parent / "shared" / "datasets" / "engine.nrrd"
    if here.resolve() != candidates[0].resolve():
        candidates.append(here)
    for path in candidates:
        if path.is_file():
            return path
    raise MsppError(
        f"default dataset Engine not found at {candidates[0]}; pass one: mspp bench --datasets FILE"
    )


def add_bench_parser(sub) -> None:
    """Add ``bench`` to the ``mspp`` subcommands."""
    b = sub.add_parser(
        "bench",
        help="time the methods: the paper's Tables 1 and 2, and VTK",
        description="Time mspp's methods over an orbit of views and write a Markdown table laid"
        " out like the paper's, a CSV and a PNG plot. Without --table, --methods or"
        " --slices-per-pass it runs the paper's cases (Table 2's with shadows, Table 1's with"
        " --shadows off) at 16..512 slices.",
    )
    b.add_argument(
        "--datasets",
        nargs="+",
        metavar="FILE",
        help="volume files (default: Engine, ../shared/datasets/engine.nrrd beside the checkout)",
    )
    c = b.add_argument_group("cases")
    c.add_argument(
        "--table",
        nargs="+",
        choices=("1", "2", "fused", "overhead", "parallel", "orbit", "series", "big"),
        help="the paper's Table 1 (no shadows: view-aligned, half-angle, MSPP 4/8/16 at 16..512"
        " slices) and/or Table 2 (shadows: half-angle, MSPP 2..6 at 32..512 slices); fused:"
        " fused MSPP n = 8/16/32 against them, the best unshadowed cases and fused n = 16"
        " with a half-side light buffer (128..512); overhead (on its own): the CPU cost per"
        " pass of every method at 8x8 and 512 slices against a raw moderngl floor, with"
        f" llvmpipe rasterising in the calling thread ({LP_ENV}=0); parallel (on its own):"
        " frames per second of a 64-frame orbit at 256x256, serial and on --workers local"
        " Dask worker processes (pip install 'mspp[parallel]'); orbit (on its own): a 36-frame"
        " orbit at 512x512 with the light fixed in world space, fused MSPP reading the light"
        " volume against fused MSPP without and with shadows and half-angle, and the light"
        " volume's build; series (on its own): a"
        " frame of the same volume against a frame of a new time step and a step's raw"
        " upload, for Engine rolled along x and a 512^3 synthetic series (fused n = 16, 256"
        " slices, 256x256); big (on its own): synthetic"
        " 1024^3 and 2048x1024x1024 uint8 volumes from zarr stores written on the fly,"
        " lazy and bricked within --max-memory against the downsampled path (half-angle,"
        " MSPP, fused; 256x256, 256 slices, 3 frames)",
    )
    c.add_argument(
        "--big-dims",
        nargs="+",
        type=_dims,
        metavar="XxYxZ",
        help="--table big: the volumes (default 1024x1024x1024 2048x1024x1024)",
    )
    add_setting(  # the render setting's flag, with the table's default
        c,
        specs(RenderSettings)["max_volume_mib"],
        default=None,
        help="--table big: the volume memory budget the bricks stream within and the"
        " downsampled path fits (default 512 MiB)",
    )
    c.add_argument(
        "--workers",
        nargs="+",
        type=positive_int(1, 64, "--workers"),
        metavar="N",
        help="--table parallel: the counts of local Dask workers to time (default 1 2)",
    )
    c.add_argument(
        "--ranks",
        nargs="+",
        type=positive_int(1, 64, "--ranks"),
        metavar="R",
        help="--table parallel: the counts of MPI ranks to time one sort-last frame on"
        " (mspp.mpi; default 1 2 4, --quick 1 2; needs mpi4py and mpiexec: pip install"
        " 'mspp[mpi]')",
    )
    c.add_argument(
        "--gallium-noop",
        action="store_true",
        help="--table overhead: on Mesa's no-op driver (GALLIUM_NOOP=1): GL state tracking and"
        " validation run, nothing is drawn, so a pass costs what it costs the CPU with a GPU"
        " that costs nothing",
    )
    c.add_argument(
        "--slice-cut",
        choices=("auto", "gpu", "cpu"),
        default="auto",
        help="the paper's tables and --table overhead: where the slice polygons are cut"
        " (mspp.Renderer.slice_cut: in the vertex shader, in NumPy; default auto: the GPU on"
        " a hardware driver, the CPU on llvmpipe; fused MSPP's covers on the GPU with auto)",
    )
    c.add_argument(
        "--slices",
        nargs="+",
        type=setting_type(SETTINGS["slices"]),
        metavar="N",
        help="slice counts (default: the table's, else 16 32 64 128 256 512)",
    )
    c.add_argument(
        "--methods",
        nargs="+",
        choices=list(METHODS),
        metavar="METHOD",
        help=f"methods to time ({', '.join(METHODS)}; default: the paper's)",
    )
    c.add_argument(
        "--slices-per-pass",
        nargs="+",
        type=setting_type(SETTINGS["slices_per_pass"]),
        metavar="n",
        help="MSPP cases, one per n (default: the paper's, 2..6 with shadows, 4 8 16 without)",
    )
    c.add_argument("--shadows", choices=("on", "off"), help="shadows for custom cases (default on)")
    c.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: both tables' cases, 16 and 32 slices, 64x64, 2 frames, 1 warm-up",
    )
    t = b.add_argument_group("timing")
    t.add_argument(
        "--frames",
        type=positive_int(1, 1000, "--frames"),
        metavar="F",
        help=f"timed frames per case over an orbit of views (default {FULL['frames']})",
    )
    t.add_argument(
        "--warmup",
        type=positive_int(0, 100, "--warmup"),
        metavar="W",
        help=f"untimed frames per case first (default {FULL['warmup']})",
    )
    o = b.add_argument_group("output")
    o.add_argument(
        "-o", "--out", default="bench-results", metavar="DIR", help="folder (default bench-results)"
    )
    o.add_argument("--name", help="file name stem (default: table1, table2, table1-2, custom)")
    o.add_argument(
        "--peers",
        nargs="+",
        choices=list(PEERS),
        help="also time other renderers on the same scene: vtk (VTK's GPU ray caster, shadows"
        " on and off), vispy (its Volume visual, no shadows); pip install 'mspp[bench]'",
    )
    o.add_argument(
        "--peer-slices",
        nargs="+",
        type=setting_type(SETTINGS["slices"], "--peer-slices"),
        metavar="N",
        help="slice counts for the peers (default: the run's largest)",
    )
    o.add_argument(
        "--breakdown",
        action="store_true",
        help="also time every pass of each case at the largest slice count (GPU ms by pass"
        " kind: eye, light, light-mrt, attenuation, fused-light, fused-eye, resolve)",
    )
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    g = b.add_argument_group("rendering")
    add_image_arguments(g)
    # the paper's slices are point-sampled: --no-preintegration times that
    add_settings(g, RenderSettings, ("preintegrate",))
    add_view_arguments(b.add_argument_group("scene"))
    b.set_defaults(func=cmd_bench, size=None, light_size=None)


def _tables(args: argparse.Namespace) -> list[Table]:
    custom = args.methods or args.slices_per_pass or args.shadows
    if args.table and custom:
        raise MsppError("--table sets the cases: leave out --methods, --slices-per-pass, --shadows")
    if args.table:
        keys = list(dict.fromkeys(args.table))
        if "overhead" in keys and len(keys) > 1:
            raise MsppError("--table overhead runs on its own (its own image size and cases)")
        quick = OVERHEAD_QUICK if keys == ["overhead"] else QUICK
        slices = args.slices or (quick["slices"] if args.quick else None)
        return [paper_table(k, slices) for k in keys]
    slices = args.slices or (QUICK["slices"] if args.quick else None)
    if args.methods or args.slices_per_pass:
        return [
            custom_table(
                args.methods, args.slices_per_pass, args.shadows != "off", slices or DEFAULT_SLICES
            )
        ]
    if args.quick and not args.shadows:
        return [paper_table("1", slices), paper_table("2", slices)]
    return [paper_table("2" if args.shadows != "off" else "1", slices or DEFAULT_SLICES)]


def _name(args: argparse.Namespace, tables: list[Table]) -> str:
    if args.name:
        if Path(args.name).name != args.name or args.name in (".", ".."):
            raise MsppError(f"--name must be a plain file name stem, got {args.name!r}")
        return args.name
    keys = [t.key for t in tables]
    stem = "custom" if "custom" in keys else "table" + "-".join(keys)
    return f"quick-{stem}" if args.quick else stem


def _scene(args: argparse.Namespace, path: Path) -> tuple[BenchScene, SceneInfo]:
    volume = load(path)
    stem = Path(path).stem
    view = view_from_args(args, volume, default_tf=stem if stem in PRESETS else "grayscale")
    name = stem.capitalize()
    cam, light = view.camera, view.light
    lo, hi = view.volume.effective_window
    info = SceneInfo(
        name=name,
        source=str(path),
        dims=volume.dims,
        window=(lo, hi),
        tf=view.tf.name,
        camera=f"orbit from azimuth {cam.azimuth:g} at elevation {cam.elevation:g},"
        f" {cam.projection} fov {cam.fov:g}, up {cam.up}; light {light.direction} in"
        f" {light.space} space, ambient {light.ambient:g}",
    )
    return BenchScene(name, view.volume, view.tf, cam, light), info


def _progress(enabled: bool):
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    return Progress(
        TextColumn("[bold]bench[/] {task.description:<42}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not (enabled and console.is_terminal),
    )


@contextmanager
def _advancing(enabled: bool, total: int):
    """A progress bar of ``total`` frames; yields the callback that advances it by one."""
    with _progress(enabled) as progress:
        task = progress.add_task("", total=total)
        yield lambda text: progress.update(task, advance=1, description=text)


def _options(args: argparse.Namespace, mode: dict) -> RunOptions:
    size = args.size or mode["size"]
    light_size = args.light_size or mode["light_size"]
    if light_size == AUTO:  # the image's larger side, as a render's default
        light_size = RenderSettings(light_size=AUTO).light_size_for(size)
    return RunOptions(
        size=size,
        light_size=light_size,
        frames=args.frames or mode["frames"],
        warmup=mode["warmup"] if args.warmup is None else args.warmup,
        precision=args.precision,
        background=args.background,
        preintegrate=settings_from_args(RenderSettings, args).get("preintegrate", True),
    )


def _out(args: argparse.Namespace) -> Path:
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise MsppError(f"output folder {out} is a file")
    return out


def _scenes(args: argparse.Namespace) -> list[tuple[BenchScene, SceneInfo]]:
    paths = [Path(p) for p in args.datasets or ()] or [default_dataset()]
    loaded = [_scene(args, p) for p in paths]
    if len({s.name for s, _ in loaded}) < len(loaded):
        raise MsppError("--datasets: give files with distinct names (tables are keyed by name)")
    return loaded


def _provenance(args: argparse.Namespace, r: Renderer) -> dict[str, str]:
    """What a report's header says it came from: command, date, GL renderer, mspp version."""
    return {
        "command": "mspp " + shlex.join(getattr(args, "argv", ["bench"])),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "gl": r.gl_description,
        "version": __version__,
    }


def cmd_bench(args: argparse.Namespace) -> int:
    """Run ``mspp bench``; returns the exit status."""
    if args.table and "orbit" in args.table:
        return _cmd_orbit(args)
    if args.table and "parallel" in args.table:
        return _cmd_parallel(args)
    if args.table and "series" in args.table:
        return _cmd_series(args)
    if args.table and "big" in args.table:
        return _cmd_big(args)
    if args.big_dims or args.max_memory:
        raise MsppError("--big-dims and --max-memory go with --table big only")
    if args.workers or args.ranks:
        raise MsppError("--workers goes with --table parallel only")
    tables = _tables(args)
    if tables[0].key == "overhead":
        return _cmd_overhead(args, tables[0])
    if args.gallium_noop:
        raise MsppError("--gallium-noop goes with --table overhead only")
    opts = _options(args, QUICK if args.quick else FULL)
    name = _name(args, tables)
    plot_require()
    peers = [load_peer(p) for p in dict.fromkeys(args.peers or ())]
    out = _out(args)
    loaded = _scenes(args)
    scenes = [s for s, _ in loaded]
    peer_slices = args.peer_slices or [max(n for t in tables for n in t.slices)]
    # peers are released after mspp's renderer (see PeerResult.release)
    with ExitStack() as releases, Renderer(size=opts.size) as r:
        r.slice_cut = args.slice_cut
        # the cases are interleaved frame by frame: each keeps its buffers (Renderer.keep_frames)
        r.keep_frames = sum(len(t.cases) for t in tables)
        check_cases(tables, r.max_targets)
        total = render_count(scenes, tables, opts)
        per_step = sum(p.RUNS_PER_VIEW for p in peers)
        total += per_step * len(scenes) * len(peer_slices) * (opts.warmup + opts.frames)
        out.mkdir(parents=True, exist_ok=True)
        with _advancing(not args.no_progress, total) as advance:
            measurements = run_tables(r, scenes, tables, opts, advance)
            breakdown = run_breakdown(r, scenes, tables, opts) if args.breakdown else None
            peer_results = []
            for p in peers:
                peer_results.append(p.run_peer(r, scenes, peer_slices, opts, out / name, advance))
                if peer_results[-1].release is not None:
                    releases.callback(peer_results[-1].release)
        if peers:
            # A peer's context is current after its last frame, and what follows (the GL
            # description, the renderer's release) issues GL calls on whatever context is
            # current: make mspp's current, for good (it is released with the renderer).
            r.ctx.__enter__()
        result = BenchResult(
            **_provenance(args, r),
            options=opts,
            scenes=[i for _, i in loaded],
            tables=tables,
            measurements=measurements,
            peers=peer_results,
        )
    md, csv_path, png = (out / f"{name}{ext}" for ext in (".md", ".csv", ".png"))
    write_markdown(md, result)
    if breakdown:
        text = breakdown_markdown(breakdown)
        with md.open("a") as f:
            f.write("\n" + text)
        print(text)
    write_csv(csv_path, result)
    plot(png, result)
    _print_summary(result)
    extra = [str(p) for pr in peer_results for p in pr.images]
    print(f"wrote {md}, {csv_path}, {png}" + "".join(f", {p}" for p in extra))
    return 0


def _cmd_overhead(args: argparse.Namespace, table: Table) -> int:
    """``--table overhead``: see :mod:`mspp.bench.overhead`."""
    for flag, given in (("--peers", args.peers), ("--breakdown", args.breakdown)):
        if given:
            raise MsppError(f"--table overhead takes no {flag}")
    opts = _options(args, OVERHEAD_QUICK if args.quick else OVERHEAD)
    name = _name(args, [table])
    out = _out(args)
    loaded = _scenes(args)
    scenes = [s for s, _ in loaded]
    before = prefer_single_thread()  # before the context: llvmpipe reads it once per process
    noop_before = os.environ.get(NOOP_ENV)
    if args.gallium_noop:
        os.environ[NOOP_ENV] = "1"
    try:
        with Renderer(size=opts.size) as r:
            if args.gallium_noop and "NOOP" not in r.gl_description:
                raise MsppError(
                    f"--gallium-noop needs a Mesa Gallium driver (this context is"
                    f" {r.gl_description}); or an earlier context of this process came first"
                )
            threading = check_threading(r.ctx, before)
            r.slice_cut = args.slice_cut
            r.keep_frames = len(table.cases)  # interleaved: each case keeps its buffers
            check_cases([table], r.max_targets)
            out.mkdir(parents=True, exist_ok=True)
            rounds = opts.warmup + opts.frames
            total = len(scenes) * len(table.slices) * rounds * (len(table.cases) + 1)
            with _advancing(not args.no_progress, total) as advance:
                runs = run_overhead(r, scenes, table, opts, advance)
            result = OverheadResult(
                **_provenance(args, r),
                options=opts,
                threading=threading,
                scenes=[i for _, i in loaded],
                runs=runs,
            )
    finally:
        if before is None:  # the context has read it; leave the environment as it was
            os.environ.pop(LP_ENV, None)
        if noop_before is None:
            os.environ.pop(NOOP_ENV, None)
    md, csv_path = (out / f"{name}{ext}" for ext in (".md", ".csv"))
    write_overhead_markdown(md, result)
    write_overhead_csv(csv_path, result)
    _print_overhead(result)
    print(f"wrote {md}, {csv_path}")
    return 0


BIG = {
    "dims": ((1024, 1024, 1024), (2048, 1024, 1024)),
    "size": (256, 256),
    "slices": 256,
    "budget": 512,
}
"""Defaults of ``--table big`` (3 frames a case)."""

BIG_QUICK = {"dims": ((128, 128, 128),), "size": (64, 64), "slices": 32, "budget": 1}


def _dims(text: str) -> tuple[int, int, int]:
    try:
        dims = tuple(int(x) for x in text.lower().split("x"))
    except ValueError:
        dims = ()
    if len(dims) != 3 or not all(1 <= d <= 1 << 16 for d in dims):
        raise argparse.ArgumentTypeError(f"expected XxYxZ (1..65536 each), got {text!r}")
    return dims


def _cmd_big(args: argparse.Namespace) -> int:
    """``--table big``: see :mod:`mspp.bench.big`."""
    from .big import rows, run_big, write_big_markdown

    if len(set(args.table)) > 1:
        raise MsppError("--table big runs on its own (its own volumes and image size)")
    for flag, value in {
        "--peers": args.peers,
        "--breakdown": args.breakdown,
        "--workers": args.workers,
        "--ranks": args.ranks,
        "--gallium-noop": args.gallium_noop,
        "--slices-per-pass": args.slices_per_pass,
        "--shadows": args.shadows,
        "--datasets": args.datasets,
    }.items():
        if value:
            raise MsppError(f"--table big takes no {flag}")
    if args.slices and len(args.slices) > 1:
        raise MsppError("--table big takes one --slices count")
    mode = BIG_QUICK if args.quick else BIG
    methods = args.methods or ("half-angle", "mspp", "mspp-fused")
    opts = {
        "size": args.size or mode["size"],
        "slices": args.slices[0] if args.slices else mode["slices"],
        "frames": args.frames or 3,
        "budget": args.max_memory or mode["budget"],
    }
    dims = args.big_dims or mode["dims"]
    out = _out(args)
    name = _name(args, []) if args.name else ("quick-big" if args.quick else "big")
    out.mkdir(parents=True, exist_ok=True)
    with _advancing(not args.no_progress, len(dims) * len(methods) * 2) as advance:
        runs = run_big(
            dims,
            size=opts["size"],
            slices=opts["slices"],
            frames=opts["frames"],
            budget_mib=opts["budget"],
            methods=methods,
            workdir=out,
            advance=lambda: advance("big"),
        )
    with Renderer(size=(8, 8)) as r:
        header = _provenance(args, r)
    md = out / f"{name}.md"
    write_big_markdown(md, runs, header, opts)
    print("\n".join(rows(runs)))
    print(f"wrote {md}")
    return 0


def _alone(
    args: argparse.Namespace, table: str, why: str, allowed: tuple[str, ...] = (), **more
) -> None:
    """A table that runs on its own (``why``: what it sets itself) and takes none of the
    case options but ``allowed`` (nor ``more``: ``slices=args.slices`` ...)."""
    if len(set(args.table)) > 1:
        raise MsppError(f"--table {table} runs on its own ({why})")
    given = {
        "--peers": args.peers,
        "--breakdown": args.breakdown,
        "--gallium-noop": args.gallium_noop,
        **{f"--{k}": v for k, v in more.items()},
        "--methods": args.methods,
        "--slices-per-pass": args.slices_per_pass,
        "--shadows": args.shadows,
        "--workers": args.workers if table != "parallel" else None,
        "--ranks": args.ranks if table != "parallel" else None,
        "--big-dims": args.big_dims,
        "--max-memory": args.max_memory,
    }
    for flag, value in given.items():
        if value and flag not in allowed:
            raise MsppError(f"--table {table} takes no {flag}")


def _one_scene(args: argparse.Namespace, table: str) -> tuple[BenchScene, SceneInfo]:
    loaded = _scenes(args)
    if len(loaded) > 1:
        raise MsppError(f"--table {table} times one dataset: give one --datasets FILE")
    return loaded[0]


def _cmd_series(args: argparse.Namespace) -> int:
    """``--table series``: see :mod:`mspp.bench.series`."""
    from .parallel import cpu_line
    from .series import engine_series, run_series, series_markdown, synthetic_series
    from .series import write_series_csv

    _alone(args, "series", "its own image size and frames", ("--slices-per-pass",))
    mode = SERIES_QUICK if args.quick else SERIES
    opts = _options(args, mode)
    slices = args.slices[0] if args.slices else (32 if args.quick else 256)
    n = args.slices_per_pass[0] if args.slices_per_pass else 16
    name = _name(args, []) if args.name else ("quick-series" if args.quick else "series")
    out = _out(args)
    scene, info = _one_scene(args, "series")
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    side = mode["side"]
    with _advancing(not args.no_progress, 4 * opts.frames) as advance:
        runs.append(run_series(info.name, engine_series(scene), scene, opts, slices, n, advance))
        synthetic = synthetic_series(side)
        runs.append(run_series(f"synthetic {side}^3", synthetic, scene, opts, slices, n, advance))
        del synthetic
    with Renderer(size=(8, 8)) as r:
        header = _provenance(args, r)
    md, csv_path = (out / f"{name}{ext}" for ext in (".md", ".csv"))
    text = series_markdown(runs, header, opts, cpu_line(), slices, n)
    md.write_text(text)
    write_series_csv(csv_path, runs)
    print(text)
    print(f"wrote {md}, {csv_path}")
    return 0


def _cmd_parallel(args: argparse.Namespace) -> int:
    """``--table parallel``: see :mod:`mspp.bench.parallel` and :mod:`mspp.bench.mpi`."""
    from .mpi import mpi_markdown, run_mpi, write_mpi_csv
    from .parallel import cpu_line, run_parallel, write_parallel_csv, write_parallel_markdown

    _alone(args, "parallel", "its own image size and frames", slices=args.slices)
    opts = _options(args, PARALLEL_QUICK if args.quick else PARALLEL)
    workers = list(dict.fromkeys(args.workers or (1, 2)))
    name = _name(args, []) if args.name else ("quick-parallel" if args.quick else "parallel")
    out = _out(args)
    scene, info = _one_scene(args, "parallel")
    out.mkdir(parents=True, exist_ok=True)
    ranks = list(dict.fromkeys(args.ranks or ((1, 2) if args.quick else (1, 2, 4))))
    methods = MPI_METHODS_QUICK if args.quick else MPI_METHODS
    mpi_opts = dataclasses.replace(opts, frames=min(opts.frames, MPI_FRAMES), warmup=1)
    total = opts.frames * (1 + len(workers)) + len(methods) + len(ranks)
    with _advancing(not args.no_progress, total) as advance:
        runs = run_parallel(scene, opts, workers, advance)
        mpi_runs = run_mpi(scene, mpi_opts, ranks, methods, advance)
    with Renderer(size=(8, 8)) as r:
        header = _provenance(args, r)
    md, csv_path = (out / f"{name}{ext}" for ext in (".md", ".csv"))
    write_parallel_markdown(md, runs, header, info.name, opts)
    write_parallel_csv(csv_path, runs)
    with md.open("a") as f:
        f.write("\n".join(mpi_markdown(mpi_runs, mpi_opts)) + "\n")
    mpi_csv = out / f"{name}-mpi.csv"
    write_mpi_csv(mpi_csv, mpi_runs)
    from rich.console import Console
    from rich.table import Table as RichTable

    rt = RichTable(
        title=f"{info.name}, {opts.frames} frames at {opts.size[0]}x{opts.size[1]}",
        caption=cpu_line(),
    )
    for col in ("run", "s", "frames/s", "speed-up"):
        rt.add_column(col, justify="left" if col == "run" else "right")
    for run in runs:
        rt.add_row(
            run.label, f"{run.seconds:.2f}", f"{run.fps:.2f}", f"{run.fps / runs[0].fps:.2f}x"
        )
    Console().print(rt)
    mt = RichTable(title=f"one sort-last frame at {opts.size[0]}x{opts.size[1]}, ms on rank 0")
    for col in ("method", "run", "frame", "wait", "allreduce", "read-back", "composite"):
        mt.add_column(col, justify="left" if col in ("method", "run") else "right")
    for run in mpi_runs:
        parts = [run.frame_ms]
        if run.ranks > 1:
            parts += [run.wait_ms, run.allreduce_ms, run.readback_ms, run.composite_ms]
        mt.add_row(run.method, run.label, *(f"{v:.1f}" for v in parts))
    Console().print(mt)
    print(f"wrote {md}, {csv_path}, {mpi_csv}")
    return 0


def _cmd_orbit(args: argparse.Namespace) -> int:
    """``--table orbit``: see :mod:`mspp.bench.orbit_table`."""
    from .orbit_table import (
        ORBIT_CASES,
        cpu_line,
        orbit_rows,
        run_orbit,
        write_orbit_csv,
        write_orbit_markdown,
    )

    _alone(args, "orbit", "its own cases and frames", workers=args.workers)
    mode = ORBIT_QUICK if args.quick else ORBIT
    if args.slices and len(args.slices) > 1:
        raise MsppError("--table orbit takes one --slices count")
    slices = args.slices[0] if args.slices else mode["slices"]
    opts = _options(args, mode)
    name = _name(args, []) if args.name else ("quick-orbit" if args.quick else "orbit")
    out = _out(args)
    scene, info = _one_scene(args, "orbit")
    out.mkdir(parents=True, exist_ok=True)
    total = 7 + opts.frames * len(ORBIT_CASES)
    with Renderer(size=opts.size) as r:
        header = _provenance(args, r)
        with _advancing(not args.no_progress, total) as advance:
            result = run_orbit(r, scene, opts, slices, advance)
    md, csv_path = (out / f"{name}{ext}" for ext in (".md", ".csv"))
    write_orbit_markdown(md, result, header, info.name, opts)
    write_orbit_csv(csv_path, result)
    from rich.console import Console
    from rich.table import Table as RichTable

    nx, ny, nz = result.light_volume
    rt = RichTable(
        title=f"{info.name}, {opts.frames}-frame orbit at {opts.size[0]}x{opts.size[1]},"
        f" {slices} slices; light volume {nx} x {ny} x {nz}",
        caption=f"(a)/(b) {result.overhead:.2f} (target <= 1.3); (c)/((a) + build/"
        f"{opts.frames}) {result.speedup:.2f} (target >= 2); {cpu_line()}",
    )
    for col in ("case", "ms per frame", "against (b)"):
        rt.add_column(col, justify="left" if col == "case" else "right")
    for row in orbit_rows(result):
        rt.add_row(*row)
    Console().print(rt)
    print(f"wrote {md}, {csv_path}")
    return 0


def _print_overhead(result: OverheadResult) -> None:
    from rich.console import Console
    from rich.table import Table as RichTable

    console = Console()
    for run in result.runs:
        head, rows = overhead_grid(run, short=True)
        rt = RichTable(
            title=f"{run.dataset}, {run.slices} slices, CPU cost per pass ({result.gl})",
            caption=result.threading.describe(),
        )
        # a terminal's width: no spread, and the renderer's split only where it reports one
        keep = [
            i
            for i, col in enumerate(head)
            if col != "p25-p75" and (not col.endswith(" ms") or any(r[i] for r in rows))
        ]
        for i in keep:
            rt.add_column(head[i], justify="left" if head[i] in ("Case", "") else "right")
        for row in rows:
            rt.add_row(*(row[i] for i in keep))
        console.print(rt)
        for line in fused_ratio_lines(run):
            console.print(line)


def _print_summary(result: BenchResult) -> None:
    from rich.console import Console
    from rich.table import Table as RichTable

    console = Console()
    for s in result.scenes:
        for t in result.tables:
            n = t.slices[-1]
            rt = RichTable(title=f"{s.name}, {t.title}, {n} slices ({result.gl})")
            for col in ("case", "", "GPU ms", "wall ms", "passes", "draw calls"):
                rt.add_column(col, justify="left" if col in ("case", "") else "right")
            for c in t.cases:
                m = result.cell(s.name, t.key, c.label, n)
                if m is not None:
                    rt.add_row(
                        c.label,
                        c.description,
                        f"{m.gpu.median:.2f}",
                        f"{m.wall.median:.2f}",
                        str(m.passes),
                        str(m.draw_calls),
                    )
            console.print(rt)
