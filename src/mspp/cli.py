"""The ``mspp`` command: ``render``, ``compare``, ``demo``, ``info``, ``series``, ``view``
(:mod:`mspp.viewer`), ``serve`` (:mod:`mspp.serve`) and ``bench`` (:mod:`mspp.bench.cli`).

The options every command shares live in :mod:`mspp.options` (declared once, turned into scene
objects once), so render, compare, demo, view and bench take the same flags with the same
meaning; images are written atomically by :mod:`mspp.output`.

User mistakes print one line ``mspp: error: ...`` and exit with status 2, without a traceback
and without writing any output file.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path


from . import __version__
from .errors import MsppError, MsppWarning
from .io import READERS
from .methods import METHODS
from .options import (
    Scene,
    add_input_arguments,
    add_overlay_argument,
    add_scene_arguments,
    add_transparent_argument,
    float_in,
    load_from_args,
    read_arguments,
    parse_size,
    positive_int,
    scene_from_args,
)
from .animate import DEFAULT_FPS, MAX_ELEVATION_SWEEP, MAX_FPS
from .output import save_image
from .renderer import Renderer
from .overlays import OVERLAYS
from .scene import MAX_SLICES_PER_PASS

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
ALPHA_SUFFIXES = (".png", ".tif", ".tiff")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"mspp: error: {message} (see '{self.prog} --help')\n")


# -- commands --------------------------------------------------------------------------------


def _check_writable(path: Path) -> None:
    """Refuse an output path that cannot become a file, before any work is done."""
    if not path.parent.resolve().is_dir():
        raise MsppError(f"output folder {path.parent} does not exist")
    if path.is_dir():
        raise MsppError(f"output {path} is a directory; give a file name")


def _check_output(path: Path) -> None:
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise MsppError(f"output {path} must end in one of {', '.join(IMAGE_SUFFIXES)}")
    _check_writable(path)


def _print_stats(renderer: Renderer, extra: Sequence[tuple[str, str]] = ()) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"frame statistics, warm frame ({renderer.gl_description})", show_header=False
    )
    for label, value in [*renderer.stats.as_rows(), *extra]:
        table.add_row(label, value)
    Console().print(table)


def _mpi_render(scene: Scene, out: Path, args: argparse.Namespace) -> None:
    """``--mpi``: this rank's share of the frame (mspp.mpi); rank 0 writes the image. Only
    rank 0 reports a mistake (every rank meets the same one), the others exit 2 quietly."""
    from .mpi import SortLastRenderer, world

    comm = world()
    try:
        with SortLastRenderer(comm, size=scene.size, settings=scene.settings) as r:
            image = r.render(scene.volume, **scene.render_kwargs())
            if image is not None:
                save_image(image, out)
            if args.stats:  # a warm frame, as without --mpi
                r.render(scene.volume, **scene.render_kwargs())
                if comm.rank == 0:
                    _print_stats(r.renderer, r.mpi_stats.as_rows())
    except MsppError:
        if comm.rank == 0:
            raise
        raise SystemExit(2) from None


def _render_scene(scene: Scene, out: Path, args: argparse.Namespace) -> None:
    turntable = getattr(args, "turntable", None)
    if getattr(args, "mpi", False):
        _mpi_render(scene, out, args)
        return
    if turntable and getattr(args, "dask", None):
        _dask_turntable(scene, out, turntable, args)
        return
    with Renderer(size=scene.size, settings=scene.settings) as r:
        if turntable:
            _write_turntable(r, scene, out, turntable, args)
            return
        image = r.render(scene.volume, **scene.render_kwargs())
        if args.overlay:
            from .overlays import draw

            image = draw(image, scene.volume, scene.tf, scene.camera, args.overlay)
        if getattr(args, "inset_attenuation", False):
            from .figures import inset

            buffer = r.light_buffer()
            if buffer is None:
                raise MsppError("--inset-attenuation needs a shadowed frame (drop --no-shadows)")
            image = inset(image, buffer)
        save_image(image, out)
        if args.stats:
            # A second, warm frame: the first pays for shader compilation and uploads, and
            # llvmpipe gives no timer result for it.
            r.render(scene.volume, **scene.render_kwargs())
            _print_stats(r)


def _write_turntable(
    r: Renderer, scene: Scene, out: Path, frames: int, args: argparse.Namespace
) -> None:
    from rich.progress import Progress

    from .animate import write_turntable

    kw = scene.render_kwargs()
    camera = kw.pop("camera")
    with Progress(transient=True) as bar:
        task = bar.add_task(f"turntable {out.name}", total=frames)
        write_turntable(
            r,
            scene.volume,
            out,
            frames,
            camera=camera,
            fps=DEFAULT_FPS if args.fps is None else args.fps,
            elevation_sweep=args.elevation_sweep,
            progress=lambda done, total: bar.update(task, completed=done),
            overlays=args.overlay,
            **kw,
        )


def _dask_turntable(scene: Scene, out: Path, frames: int, args: argparse.Namespace) -> None:
    """The turntable's frames rendered on Dask workers (:mod:`mspp.distributed`)."""
    from rich.progress import Progress

    from .animate import check_animation, orbit, save_animation
    from .distributed import connect, iter_frames

    fps = DEFAULT_FPS if args.fps is None else args.fps
    check_animation(out, fps)
    kw = scene.render_kwargs()
    cameras = orbit(kw.pop("camera"), frames, args.elevation_sweep)
    with connect(args.dask) as client, Progress(transient=True) as bar:
        task = bar.add_task(f"turntable {out.name} on {args.dask}", total=frames)
        images = iter_frames(
            client,
            scene.volume,
            [{"camera": c} for c in cameras],
            size=scene.size,
            settings=scene.settings,
            shared={**kw, "overlays": args.overlay},
            progress=lambda done, total: bar.update(task, completed=done),
        )
        save_animation(out, images, fps)  # encoded in order as they come


def cmd_series(args: argparse.Namespace) -> int:
    """``mspp series INPUT...``: ``mspp render INPUT --series`` for one input, and for several
    files the series they make."""
    from .series import load_series

    options, read = read_arguments(args)
    source = args.input[0] if len(args.input) == 1 else args.input
    return _write_series(load_series(source, options, **read), Path(args.output), args)


def _write_series(series, out: Path, args: argparse.Namespace) -> int:
    """Every step of ``series`` from one view, with the first step's window, into the
    animation ``out``: read, rendered and encoded one step at a time (an MP4 holds one
    frame), or on Dask workers that each read their own steps."""
    from rich.progress import Progress

    from .animate import animation_writer, check_animation

    fps = DEFAULT_FPS if args.fps is None else args.fps
    check_animation(out, fps)
    _check_writable(out)
    scene = scene_from_args(args, series[0])
    series = series.with_window(scene.volume.effective_window)
    kw = {**scene.render_kwargs(), "overlays": args.overlay}
    count = len(series)
    with Progress(transient=True) as bar, animation_writer(out, fps) as add:
        task = bar.add_task(f"series {out.name}" + (f" on {args.dask}" if args.dask else ""))
        bar.update(task, total=count)
        if args.dask:
            from .distributed import connect, iter_frames

            steps = [{"volume": series.step_ref(k)} for k in range(1, count)]
            with connect(args.dask) as client:
                images = iter_frames(
                    client,
                    scene.volume,
                    [{}, *steps],
                    size=scene.size,
                    settings=scene.settings,
                    shared=kw,
                    progress=lambda done, total: bar.update(task, completed=done),
                )
                for image in images:  # encoded in order as they come: a few held at once
                    add(image)
        else:
            with Renderer(size=scene.size, settings=scene.settings) as r:
                for k, step in enumerate(series.playing(r)):  # step k+1 read, uploaded
                    add(r.render(scene.volume if k == 0 else step, **kw))
                    bar.update(task, completed=k + 1)
    print(f"wrote {out} ({count} time steps)")
    return 0


def _check_transparent_output(path: Path, args: argparse.Namespace) -> None:
    if getattr(args, "transparent", False) and path.suffix.lower() not in ALPHA_SUFFIXES:
        raise MsppError(
            f"--transparent needs an image format with alpha ({', '.join(ALPHA_SUFFIXES)}),"
            f" not {path}"
        )


def _check_render_output(path: Path, args: argparse.Namespace) -> None:
    turntable = getattr(args, "turntable", None)
    sweep = ("--elevation-sweep", args.elevation_sweep)
    dask = ("--dask", args.dask is not None)
    for flag, given in (("--fps", args.fps is not None), sweep, dask):
        if given and not turntable:
            raise MsppError(f"{flag} applies to a turntable (or --series): give --turntable K")
    if args.mpi:
        from .mpi import world

        given = [
            f
            for f, on in (
                ("--turntable", turntable),
                ("--overlay", args.overlay),
                ("--inset-attenuation", args.inset_attenuation),
            )
            if on
        ]
        if given:
            raise MsppError(f"--mpi renders the volume alone; leave out {given[0]}")
        world()  # refuses a process no MPI launcher started, before any work
    if turntable:
        from .animate import ANIMATION_SUFFIXES

        if path.suffix.lower() not in ANIMATION_SUFFIXES:
            raise MsppError(f"--turntable writes {' or '.join(ANIMATION_SUFFIXES)}, not {path}")
        if args.transparent:
            raise MsppError("--transparent needs PNG or TIFF images; a turntable has no alpha")
        _check_writable(path)
        return
    _check_transparent_output(path, args)
    _check_output(path)


def cmd_render(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if args.series:
        from .series import load_series

        if args.turntable:
            raise MsppError("--series and --turntable: give one (a series is one view)")
        if args.elevation_sweep:
            raise MsppError("--elevation-sweep applies to a turntable: give --turntable K")
        if args.transparent:
            raise MsppError("--transparent needs PNG or TIFF images; a series has no alpha")
        if args.mpi:
            raise MsppError("--mpi renders one volume: leave out --series")
        options, read = read_arguments(args)
        return _write_series(load_series(args.input, options, **read), out, args)
    _check_render_output(out, args)
    volume = load_from_args(args)
    _render_scene(scene_from_args(args, volume), out, args)
    if not args.mpi or _mpi_rank() == 0:  # under MPI, rank 0 wrote it
        print(f"wrote {out}")
    return 0


def _mpi_rank() -> int:
    from .mpi import world

    return int(world().rank)


def cmd_compare(args: argparse.Namespace) -> int:
    from .figures import compare

    out = Path(args.output)
    _check_output(out)
    volume = load_from_args(args)
    scene = scene_from_args(args, volume)
    ns = args.compare_n
    with Renderer(size=scene.size, settings=scene.settings) as r:
        hi = METHODS[args.compare_method].max_slices_per_pass(r.max_targets, scene.settings.shadows)
        if not all(1 <= n <= hi for n in ns):
            raise MsppError(f"--compare-n values must lie in 1..{hi} for {args.compare_method}")
        figure, scores = compare(
            r,
            scene.volume,
            slices_per_pass=ns,
            method=args.compare_method,
            **scene.render_kwargs(),
        )
    save_image(figure, out)
    lv = " with the light volume" if scene.settings.light_volume else ""
    for n, db in scores.items():
        print(f"{args.compare_method} n={n}{lv}: PSNR {db:.2f} dB against half-angle")
    print(f"wrote {out}")
    return 0


DEMO_TF = "ct-bone"


def cmd_demo(args: argparse.Namespace) -> int:
    from .data import default_volume

    out = Path(args.output)
    _check_transparent_output(out, args)
    _check_output(out)
    volume = default_volume()
    _render_scene(
        scene_from_args(args, volume, default_tf=DEMO_TF, default_up="-z", default_window="full"),
        out,
        args,
    )
    print(f"wrote {out} ({volume.name}, embedded default dataset)")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from .info import describe, histogram_png

    if args.histogram is not None:
        if Path(args.histogram).suffix.lower() != ".png":
            raise MsppError(f"--histogram {args.histogram} must end in .png")
        _check_writable(Path(args.histogram))
    from dataclasses import replace

    from .series import load_series

    options, read = read_arguments(args)
    series = load_series(args.input, options, **read)
    v = series[0]
    if len(series) > 1:  # a 4-D file, a t axis, a folder or glob of volumes: its first step
        v = replace(v, meta={**v.meta, "time steps": f"{series.describe()} (step 0 below)"})
    kw = dict(bins=args.bins, brick_size=args.brick_size, budget_mib=args.max_memory)
    print(describe(v, str(args.input), **kw))
    if args.histogram is not None:
        out = Path(args.histogram)
        histogram_png(v, out)
        print(f"wrote {out}")
    return 0


def cmd_pyramid(args: argparse.Namespace) -> int:
    from .io.zarrstore import is_url
    from .pyramid import default_output, write_pyramid

    if args.output is not None:
        out = Path(args.output)
    elif is_url(args.input):
        raise MsppError(f"give -o OUT.zarr for the pyramid of {args.input}")
    else:
        out = default_output(args.input)
    v = load_from_args(args)
    dims = write_pyramid(v, out, args.levels)
    shapes = ", ".join(" x ".join(map(str, d)) for d in dims)
    print(f"wrote {out} ({len(dims)} levels: {shapes})")
    return 0


def _viewer_state(args: argparse.Namespace):
    """The volume or time series of ``view`` and ``serve`` and its scene, as a
    :class:`~mspp.viewer.state.ViewerState`, and the frame size."""
    from .series import load_series
    from .viewer.state import ViewerState

    options, read = read_arguments(args)
    source = args.input[0] if len(args.input) == 1 else args.input
    series = load_series(source, options, **read)  # read a step at a time as it plays
    if len(args.input) > 1:  # files named one by one are checked before a window opens
        series.check_steps()
    scene = scene_from_args(args, series[0])
    window = scene.volume.effective_window
    frames = series.with_window(window)
    previews = []
    if len(series) == 1 and len(args.input) == 1:  # a pyramid's coarse level, where one is
        from .pyramid import load_preview

        preview = load_preview(args)
        if preview is not None:
            previews = [preview.with_window(window)]
    state = ViewerState(
        previews=previews,
        frames=frames,
        tf=scene.tf,
        camera=scene.camera,
        light=scene.light,
        illumination=scene.illumination,
        settings=scene.settings,
        home=scene.camera,
        playing=getattr(args, "play", False),
        meshes=tuple(scene.meshes),
        ground=scene.ground,
        overlays=getattr(args, "overlay", ()),
    )
    return state, scene.size


def cmd_view(args: argparse.Namespace) -> int:
    script = None
    if args.script is not None:
        from .viewer.script import load_script

        script = load_script(args.script)
    state, size = _viewer_state(args)
    from .viewer.app import ViewerApp

    app = ViewerApp(
        state,
        size,
        screenshot_size=args.screenshot_size,
        screenshot_dir=Path("."),
        visible=not args.hidden,
    )
    try:
        app.run(script)
    finally:
        app.release_all()
    for path in app.screenshots_written:
        print(f"wrote {path}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    try:
        from .serve.server import new_token, parse_host, serve
    except ImportError:
        raise MsppError('mspp serve needs aiohttp: pip install "mspp[serve]"') from None

    host = parse_host(args.host)
    if args.token is not None and len(args.token) < 16:
        raise MsppError("--token must be at least 16 characters (or leave it out for a new one)")
    token = args.token or new_token()
    state, size = _viewer_state(args)
    serve(
        state,
        size,
        host=host,
        port=args.port,
        token=token,
        max_clients=args.max_clients,
        announce=lambda line: print(line, flush=True),
    )
    return 0


def _add_dask_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--dask",
        default=None,
        metavar="local:N|ADDRESS",
        help=f"render {what} on Dask workers (mspp.distributed): local:N starts N worker"
        " processes here, ADDRESS is a running scheduler's (tcp://host:8786); pip install"
        " 'mspp[parallel]'",
    )


def build_parser() -> argparse.ArgumentParser:
    """The full ``mspp`` argument parser."""
    parser = _Parser(prog="mspp", description="Volume rendering with MSPP volume shadows.")
    parser.add_argument("--version", action="version", version=f"mspp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "render",
        help="render a volume file to an image",
        description="Render a volume to an image.",
    )
    add_input_arguments(r)
    r.add_argument("-o", "--output", required=True, metavar="OUT.png")
    r.add_argument("--stats", action="store_true", help="print frame statistics")
    r.add_argument(
        "--inset-attenuation",
        action="store_true",
        help="draw the final light attenuation buffer as an inset at the bottom left",
    )
    r.add_argument(
        "--series",
        action="store_true",
        help="INPUT is a time series (a 4-D NIfTI, an OME-Zarr with a t axis, a folder or a"
        " quoted glob of volume files): every step from one view, with the first step's"
        " window, written as OUT.gif or OUT.mp4 (--fps steps per second, --dask)",
    )
    r.add_argument(
        "--turntable",
        type=positive_int(1, 3600, "--turntable"),
        default=None,
        metavar="K",
        help="K frames around the orbit, written as OUT.gif or OUT.mp4",
    )
    r.add_argument(
        "--fps",
        type=float_in(0.0, MAX_FPS, "--fps", above_lo=True),
        default=None,
        metavar="F",
        help=f"turntable frames (or --series steps) per second (default {DEFAULT_FPS:g}; a"
        " GIF keeps hundredths of a second per frame)",
    )
    r.add_argument(
        "--elevation-sweep",
        type=float_in(0.0, MAX_ELEVATION_SWEEP, "--elevation-sweep"),
        default=0.0,
        metavar="DEG",
        help="turntable: the elevation swings DEG up and down about --elevation, once per turn"
        " (default 0)",
    )
    _add_dask_argument(
        r, "the turntable's frames (--series: the steps, each worker reading its own)"
    )
    r.add_argument(
        "--mpi",
        action="store_true",
        help="sort-last rendering on MPI (mspp.mpi): run as 'mpiexec -n N mspp render ..."
        " --mpi', each rank drawing a slab of the volume's bricks, rank 0 writing the image;"
        " pip install 'mspp[mpi]'",
    )
    add_transparent_argument(r)
    add_overlay_argument(r)
    add_scene_arguments(r)
    r.set_defaults(func=cmd_render)

    c = sub.add_parser(
        "compare",
        help="half-angle next to MSPP with difference images and PSNR",
        description="Half-angle slicing next to MSPP (n = 2..6 by default) of the same scene,"
        " over their differences (x10) with PSNR, as the paper's Fig. 7 and 9.",
    )
    add_input_arguments(c)
    c.add_argument("-o", "--output", required=True, metavar="OUT.png")
    c.add_argument(
        "--compare-n",
        type=lambda t: [
            positive_int(1, MAX_SLICES_PER_PASS, "--compare-n")(x) for x in t.split(",")
        ],
        default=[2, 3, 4, 5, 6],
        metavar="N,N,...",
        help="slices per pass to compare (default 2,3,4,5,6)",
    )
    comparable = [name for name, m in METHODS.items() if m.comparable]
    c.add_argument(
        "--compare-method",
        choices=comparable,
        default=comparable[0],
        help=f"the method set against half-angle (default {comparable[0]})",
    )
    add_scene_arguments(c)
    c.set_defaults(func=cmd_compare)

    d = sub.add_parser(
        "demo",
        help="render the embedded default dataset",
        description="Render the embedded default dataset (VTK headsq, BSD-3).",
    )
    d.add_argument("-o", "--output", default="demo.png", metavar="OUT.png")
    d.add_argument("--stats", action="store_true", help="print frame statistics")
    d.add_argument(
        "--inset-attenuation",
        action="store_true",
        help="draw the final light attenuation buffer as an inset at the bottom left",
    )
    add_transparent_argument(d)
    add_overlay_argument(d)
    add_scene_arguments(d)
    d.set_defaults(func=cmd_demo)

    i = sub.add_parser(
        "info",
        help="describe a volume file",
        description="Format, dims, dtype, spacing, value range, NaN count, histogram and a"
        f" suggested window of a volume ({', '.join(READERS)}, DICOM or TIFF folders).",
    )
    add_input_arguments(i)
    i.add_argument("--bins", type=positive_int(2, 200, "--bins"), default=16, help="histogram rows")
    i.add_argument(
        "--histogram", default=None, metavar="OUT.png", help="also plot the histogram (matplotlib)"
    )
    i.set_defaults(func=cmd_info)

    y = sub.add_parser(
        "pyramid",
        help="write a multiscale pyramid (OME-Zarr) of a volume beside it",
        description="Block averages of the volume over 2, 4, 8... voxels, with the volume"
        " itself as level 0, as an OME-Zarr multiscale store (default INPUT.pyramid.zarr"
        " beside the input): mspp view draws its interaction frames from a coarse level.",
    )
    add_input_arguments(y)
    y.add_argument("-o", "--output", default=None, metavar="OUT.zarr", help="the store to write")
    y.add_argument(
        "--levels",
        type=positive_int(1, 32, "--levels"),
        default=None,
        metavar="N",
        help="levels, the full resolution included (default: until an axis of at most 64)",
    )
    y.set_defaults(func=cmd_pyramid)

    t = sub.add_parser(
        "series",
        help="render a time series to an animation",
        description="Render every time step of a series (several volume files, or a folder of"
        " them, sorted by name) from one view, with the first step's value window, into an"
        " animated GIF or MP4, one frame per step.",
    )
    add_input_arguments(t, series=True)
    t.add_argument("-o", "--output", required=True, metavar="OUT.gif")
    t.add_argument(
        "--fps",
        type=float_in(0.0, MAX_FPS, "--fps", above_lo=True),
        default=None,
        metavar="F",
        help=f"frames (time steps) per second (default {DEFAULT_FPS:g})",
    )
    _add_dask_argument(t, "the steps, each worker reading its own from the files,")
    add_overlay_argument(t)
    add_scene_arguments(t)
    t.set_defaults(func=cmd_series)

    v = sub.add_parser(
        "view",
        help="open a volume (or a time series) in an interactive window",
        description="Interactive viewer (glfw + imgui): orbit, zoom, pan, move the light, edit"
        " the transfer function. The view has --size's size and aspect; the panel is docked"
        " beside it (drag its left edge to widen it, its arrow collapses it, TAB hides it)."
        " Keys: H or F1 for help.",
    )
    add_input_arguments(v, series=True)
    v.add_argument(
        "--script",
        default=None,
        metavar="EVENTS.json",
        help="replay scripted events (resize, drag, pointer, scroll, key, set, screenshot,"
        " stats, wait, quit) and exit",
    )
    v.add_argument("--play", action="store_true", help="start playing the time series")
    v.add_argument("--hidden", action="store_true", help="do not show the window (scripts)")
    v.add_argument(
        "--screenshot-size",
        type=parse_size,
        default=None,
        metavar="WxH",
        help="the S key and the screenshot button render the volume at this size offscreen"
        " (default: the view's size on screen)",
    )
    add_transparent_argument(v)
    add_overlay_argument(v, default=",".join(OVERLAYS))
    add_scene_arguments(v)
    v.set_defaults(func=cmd_view)

    w = sub.add_parser(
        "serve",
        help="serve an interactive view of a volume (or a time series) to a web browser",
        description="Serve an interactive view to a web browser: frames stream over a"
        " websocket (JPEG while dragging, PNG when still), the page sends the mouse, keys and"
        " its controls back. Listens on 127.0.0.1 unless --host says otherwise; the page and"
        " the socket need the token in the printed URL.",
    )
    add_input_arguments(w, series=True)
    w.add_argument(
        "--host",
        default="127.0.0.1",
        help="the address to listen on (default 127.0.0.1, this machine only; 0.0.0.0: every"
        " interface, for anyone who has the token)",
    )
    w.add_argument(
        "--port",
        type=positive_int(0, 65535, "--port"),
        default=8000,
        help="the TCP port (default 8000; 0: a free one, printed)",
    )
    w.add_argument(
        "--token",
        default=None,
        help="the token the page and the socket must carry (default: a new random one,"
        " printed in the URL); at least 16 characters",
    )
    w.add_argument(
        "--max-clients",
        type=positive_int(1, 256, "--max-clients"),
        default=16,
        help="browser pages connected at once, at most (default 16)",
    )
    add_overlay_argument(w, default=",".join(OVERLAYS))
    add_scene_arguments(w)
    w.set_defaults(func=cmd_serve)

    from .bench.cli import add_bench_parser  # the bench builds on this module's helpers

    add_bench_parser(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """mspp's own warnings as one line each; others as Python prints them."""
    if issubclass(category, MsppWarning):
        print(f"mspp: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


_NEGATIVE_LIST = re.compile(r"^-[\d.][\d.eE+-]*(,[-\d.eE+]*)+$")
_NEGATIVE_AXIS = re.compile(r"^-[xyz]$")
AXIS_OPTIONS = ("--up",)
"""Options whose value is an axis (``-z``): argparse would read ``-z`` as an option."""


def join_negative_lists(argv: Sequence[str]) -> list[str]:
    """``--light-dir -1,-1,-1`` as ``--light-dir=-1,-1,-1`` and ``--up -z`` as ``--up=-z``:
    argparse takes a value that starts with ``-`` and is not a plain number for an option."""
    out: list[str] = []
    for token in argv:
        last = out[-1] if out else ""
        value = _NEGATIVE_LIST.match(token) or (
            last in AXIS_OPTIONS and _NEGATIVE_AXIS.match(token)
        )
        if last.startswith("--") and "=" not in last and value:
            out[-1] = f"{last}={token}"
        else:
            out.append(token)
    return out


def _other_rank(args: argparse.Namespace) -> bool:
    """Whether this is an MPI rank other than 0 of an ``--mpi`` run."""
    if not getattr(args, "mpi", False):
        return False
    try:
        return _mpi_rank() != 0
    except MsppError:  # no launcher, no mpi4py: a single process, which reports it
        return False


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for user errors)."""
    parser = build_parser()
    argv = join_negative_lists(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        with warnings.catch_warnings():
            # under --mpi every rank meets the same warnings: rank 0 says them
            warnings.simplefilter("ignore" if _other_rank(args) else "always", MsppWarning)
            warnings.showwarning = _show_warning
            return args.func(args)
    except MsppError as exc:
        if not _other_rank(args):  # under --mpi every rank meets the mistake: rank 0 says it
            print(f"mspp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mspp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `mspp info ... | head`: the reader has gone, so have we
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
