"""Command-line options shared by every command that reads or draws a volume.

Added once (``add_*_arguments``) and turned into scene objects once (``load_from_args``,
``view_from_args``, ``scene_from_args``), so ``render``, ``compare``, ``demo``, ``view`` and
``bench`` take the same flags with the same meaning. The options of the scene dataclasses'
settings are made from their declarations (:mod:`mspp.settings`: flag, help, default, choices,
and a type that checks the value as the dataclass does, :func:`add_setting`) and read back by
:func:`settings_from_args`; this module only says which settings each group offers, in which
order. Value parsers raise ``argparse.ArgumentTypeError`` with a message a user understands.
"""

from __future__ import annotations

import argparse
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import tfio
from .errors import InputError, MsppError, MsppWarning
from .io import DTYPES, FORMATS, ReadOptions, load
from .mesh import Ground, Mesh, mesh_transform
from .scene import (
    MAX_LIGHT_DISTANCE,
    PRESETS,
    Camera,
    DirectionalLight,
    Illumination,
    Light,
    PointLight,
    RenderSettings,
    TransferFunction,
    Volume,
)
from .resample import machine_budget
from .settings import AUTO, Setting, specs
from .windows import WINDOW_PRESETS, choose_window

# -- value parsers ---------------------------------------------------------------------------


def _floats(text: str, count: int, what: str) -> tuple[float, ...]:
    parts = text.replace(" ", "").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(
            f"{what} must be {count} comma-separated numbers, got {text!r}"
        )
    return values


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` -> ``(W, H)``."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 512x512, got {text!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"size must be 1..16384 on each side, got {text!r}")
    return w, h


def parse_vec3(text: str) -> tuple[float, float, float]:
    """``X,Y,Z`` -> three floats."""
    return _floats(text, 3, "value")  # type: ignore[return-value]


def parse_window(text: str) -> tuple[float, float] | str:
    """``LO,HI``, ``auto`` (leave the background out), ``full`` (the data range) or a preset
    name (:data:`mspp.windows.WINDOW_PRESETS`)."""
    if text in ("auto", "full") or text in WINDOW_PRESETS:
        return text
    if "," not in text:
        raise argparse.ArgumentTypeError(
            f"window must be LO,HI, auto, full or one of {', '.join(WINDOW_PRESETS)}; got {text!r}"
        )
    return parse_pair(text)


def parse_dims(text: str) -> tuple[int, int, int]:
    """``X,Y,Z`` -> three positive integers (voxel counts)."""
    parts = text.replace(" ", "").split(",")
    try:
        dims = tuple(int(p) for p in parts)
    except ValueError:
        dims = ()
    if len(dims) != 3:
        raise argparse.ArgumentTypeError(f"dims must be 3 comma-separated integers, got {text!r}")
    if min(dims) < 1:
        raise argparse.ArgumentTypeError(f"dims must be positive, got {text!r}")
    return dims  # type: ignore[return-value]


def parse_spacing(text: str) -> tuple[float, float, float]:
    """``SX,SY,SZ`` -> three positive floats."""
    v = _floats(text, 3, "spacing")
    if min(v) <= 0:
        raise argparse.ArgumentTypeError(f"spacing must be positive, got {text!r}")
    return v  # type: ignore[return-value]


def parse_pair(text: str) -> tuple[float, float]:
    """``LO,HI`` -> two floats."""
    return _floats(text, 2, "value")  # type: ignore[return-value]


def parse_colour(text: str) -> tuple[float, float, float]:
    """``R,G,B`` in [0, 1] (or 0..255 integers) -> three floats in [0, 1]."""
    v = _floats(text, 3, "colour")
    if all(0 <= x <= 1 for x in v):
        return v  # type: ignore[return-value]
    if all(0 <= x <= 255 and float(x).is_integer() for x in v):
        return tuple(x / 255 for x in v)  # type: ignore[return-value]
    raise argparse.ArgumentTypeError(f"colour components must be in 0..1 or 0..255, got {text!r}")


def _integer(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None


def positive_int(lo: int, hi: int, what: str):
    """An argparse type: an integer in ``lo..hi``, with ``what`` named in the message."""

    def parse(text: str) -> int:
        v = _integer(text, what)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{what} must be in {lo}..{hi}, got {v}")
        return v

    return parse


def float_in(lo: float, hi: float, what: str, above_lo: bool = False):
    """An argparse type: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``above_lo``),
    with ``what`` named in the message."""

    def parse(text: str) -> float:
        v = _number(text, what)
        low_ok = v > lo if above_lo else v >= lo
        if not (np.isfinite(v) and low_ok and v <= hi):
            bounds = f"{'(' if above_lo else '['}{lo:g}, {hi:g}]"
            raise argparse.ArgumentTypeError(f"{what} must lie in {bounds}, got {text}")
        return v

    return parse


def add_transparent_argument(p) -> None:
    """``--transparent`` (render, demo, view): alpha from the volume, the background left
    out (``RenderSettings.transparent``)."""
    add_setting(p, specs(RenderSettings)["transparent"])


def add_overlay_argument(p, default: str = "none") -> None:
    """``--overlay colorbar,scale,axes`` (a comma list, or ``none``): the overlays drawn over
    the image (:mod:`mspp.overlays`); ``default`` the command's (none for ``render``, all in
    the viewer)."""
    from .overlays import OVERLAYS

    def parse(text: str) -> tuple[str, ...]:
        from .overlays import parse_overlays

        try:
            return parse_overlays(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    p.add_argument(
        "--overlay",
        type=parse,
        default=parse(default),
        metavar="LIST",
        help=f"overlays drawn over the image: a comma list of {', '.join(OVERLAYS)} (colour bar"
        " of the transfer function over the value window, scale bar in the volume's units,"
        f" orientation marker), or none (default {default})",
    )


# -- options made from the settings' declarations --------------------------------------------


def parse_box(text: str, what: str = "crop") -> tuple[float, ...]:
    """``X0,X1,Y0,Y1,Z0,Z1`` -> six floats (checked by the setting)."""
    return _floats(text, 6, what)


def parse_plane(text: str, what: str = "clip plane") -> tuple[float, ...]:
    """``NX,NY,NZ,D`` -> four floats (checked by the setting)."""
    return _floats(text, 4, what)


_PARSERS = {
    "int": _integer,
    "float": _number,
    "colour": lambda text, what: parse_colour(text),
    "vec3": lambda text, what: parse_vec3(text),
    "box": parse_box,
    "planes": parse_plane,  # one plane per use of the flag
}
"""How the text of a setting's option becomes a value, by the setting's kind."""


class _AppendTuple(argparse.Action):
    """A repeated option collecting its values into a tuple (``--clip`` once per plane): the
    default stays the declared ``()``, and the setting checks how many there are."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, (*(getattr(namespace, self.dest) or ()), values))


def setting_type(spec: Setting, what: str | None = None):
    """An argparse type for a declared setting: the text parsed by its kind, then checked as the
    dataclass checks it (same range, same message), naming ``what`` (default: its flag)."""
    what = what or spec.flag

    def parse(text: str):
        if spec.auto and text == AUTO:
            return AUTO
        try:
            value = _PARSERS[spec.kind](text, what)
        except argparse.ArgumentTypeError:
            if not spec.auto:
                raise
            raise argparse.ArgumentTypeError(
                f"{what} must be an integer or {AUTO}, got {text!r}"
            ) from None
        try:
            if spec.kind == "planes":  # one plane per use of the flag
                return spec.check((value,), what)[0]
            return spec.check(value, what)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def add_setting(g, spec: Setting, **overrides) -> None:
    """Add the option of a declared setting to ``g`` (a parser or a group): its flag, help and
    metavar; a switch for a bool (``--no-shadows``) or a choice with a ``flag_value``
    (``--orthographic``), the choices of a choice, otherwise :func:`setting_type`.
    ``overrides`` replace argparse keywords (``default=None`` where the command fills the
    default in itself)."""
    kw: dict = dict(help=spec.help_text())
    if spec.is_switch:
        kw["action"] = "store_true"
    elif spec.kind == "choice":
        kw.update(choices=list(spec.choice_list()), default=spec.default)
    else:
        kw.update(type=setting_type(spec), default=spec.default, metavar=spec.metavar)
        if spec.kind == "planes":
            kw["action"] = _AppendTuple
    g.add_argument(spec.flag, **{**kw, **overrides})


def add_settings(g, cls: type, names, unset: tuple[str, ...] = ()) -> None:
    """The options of the settings ``names`` of the dataclass ``cls``, in that order; those in
    ``unset`` default to ``None`` (the command decides their default)."""
    declared = specs(cls)
    for name in names:
        add_setting(g, declared[name], **({"default": None} if name in unset else {}))


def settings_from_args(cls: type, args: argparse.Namespace) -> dict:
    """The keywords for the dataclass ``cls`` from the options its settings were given: every
    declared setting whose option the command has and that is not ``None`` (then the
    dataclass's default applies); a switch given sets its value."""
    out = {}
    for name, spec in specs(cls).items():
        if spec.dest is None or not hasattr(args, spec.dest):
            continue
        value = getattr(args, spec.dest)
        if spec.is_switch:
            value = spec.switch_value if value else spec.default
        if value is not None:
            out[name] = value
    return out


# -- shared input options --------------------------------------------------------------------


def add_input_arguments(p: argparse.ArgumentParser, series: bool = False) -> None:
    """The input options shared by every command that reads a volume (render, info, view).

    ``series``: ``INPUT [INPUT ...]`` (``view``'s time series) instead of one ``INPUT``.
    """
    p.add_argument(
        "input",
        metavar="INPUT",
        nargs="+" if series else None,
        help="volume file or folder (NRRD, NIfTI, DICOM folder, TIFF, raw, NumPy, VTK, SLC, zarr"
        " / OME-Zarr store or its URL)"
        + ("; several, or a folder of volume files, play as a time series" if series else ""),
    )
    g = p.add_argument_group("input")
    g.add_argument("--format", choices=list(FORMATS), default=None, help="skip format detection")
    g.add_argument(
        "--dims", type=parse_dims, default=None, metavar="X,Y,Z", help="raw: voxel counts"
    )
    g.add_argument("--dtype", choices=list(DTYPES), default=None, help="raw: voxel type")
    g.add_argument("--endian", choices=("little", "big"), default=None, help="raw: byte order")
    g.add_argument(
        "--header-bytes",
        type=positive_int(0, 2**62, "--header-bytes"),
        default=None,
        metavar="N",
        help="raw: bytes to skip at the start",
    )
    g.add_argument(
        "--spacing",
        type=parse_spacing,
        default=None,
        metavar="SX,SY,SZ",
        help="voxel size (raw; for other formats it overrides the file's)",
    )
    g.add_argument(
        "--max-size",
        type=positive_int(1, 1 << 20, "--max-size"),
        default=None,
        metavar="N",
        help="downsample (announced) until every axis has at most N voxels",
    )
    add_setting(g, specs(RenderSettings)["max_volume_mib"], default=None)
    add_setting(g, specs(RenderSettings)["brick_size"])
    g.add_argument(
        "--level",
        type=positive_int(0, 1 << 10, "--level"),
        default=None,
        metavar="N",
        help="OME-Zarr: the multiscales level to read (default 0, the full resolution)",
    )
    g.add_argument(
        "--missing-chunks",
        choices=("error", "fill"),
        default="error",
        help="zarr: refuse a store lacking chunks (default) or read them as its fill value",
    )
    g.add_argument(
        "--lazy",
        action="store_true",
        help="zarr (or an uncompressed NRRD, NIfTI, NPY, raw or TIFF file, mapped in place):"
        " read only the metadata first; each brick is read from the chunks under it when a"
        " frame draws it, and --max-memory bounds the GPU's brick pool (bricks stream"
        " through it) instead of downsampling",
    )


def load_from_args(args: argparse.Namespace) -> Volume:
    """Read ``args.input`` with the shared input options (raises :class:`MsppError`).

    Without ``--max-memory`` the budget is :func:`~mspp.resample.machine_budget`: the
    renderer's default, at most half the machine's memory; a volume that decodes to more is
    downsampled while it is read where the reader streams (compressed NRRD)."""
    options, read = read_arguments(args)
    return load(args.input, options, **read)


def read_arguments(args: argparse.Namespace) -> tuple[ReadOptions, dict]:
    """The input options as :func:`mspp.load`'s ``options`` and keywords (the CLI's budget,
    :func:`load_from_args`); :func:`mspp.load_series` takes the same."""
    options = ReadOptions(
        dims=args.dims,
        dtype=args.dtype,
        endian=args.endian,
        header_bytes=args.header_bytes,
        spacing=args.spacing,
    )
    mib = args.max_memory
    return options, dict(
        format=args.format,
        max_size=args.max_size,
        max_bytes=machine_budget() if mib is None else mib * 2**20,
        level=getattr(args, "level", None),
        missing_chunks=getattr(args, "missing_chunks", "error"),
        lazy=getattr(args, "lazy", False),
    )


# -- shared scene options --------------------------------------------------------------------


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The scene and render options shared by every command that draws one image.

    The method options (:func:`add_method_arguments`), the image options
    (:func:`add_image_arguments`) and the view options (:func:`add_view_arguments`); a command
    that sweeps methods itself (``bench``) takes the last two only.
    """
    g = p.add_argument_group("rendering")
    add_method_arguments(g)
    add_image_arguments(g)
    add_view_arguments(p.add_argument_group("scene"))
    add_clip_arguments(p.add_argument_group("clipping"))
    add_geometry_arguments(p.add_argument_group("geometry"))


def add_clip_arguments(g) -> None:
    """``--crop X0,X1,Y0,Y1,Z0,Z1`` and ``--clip NX,NY,NZ,D`` (repeatable)."""
    add_settings(g, RenderSettings, ("crop", "clip_planes"))


def add_method_arguments(g) -> None:
    """``--method``, ``--slices``, ``--quality``, ``--slices-per-pass``, ``--no-shadows``,
    ``--early-termination``, ``--no-empty-skip``, ``--no-preintegration``, ``--light-volume``
    and ``--light-volume-divisor``."""
    names = (
        "method",
        "slices",
        "quality",
        "slices_per_pass",
        "shadows",
        "early_termination",
        "skip_empty",
        "preintegrate",
        "light_volume",
        "light_volume_divisor",
    )
    add_settings(g, RenderSettings, names)


def add_image_arguments(g) -> None:
    """``--size``, ``--light-size``, ``--precision`` and ``--background``."""
    g.add_argument(
        "--size",
        type=parse_size,
        default=(512, 512),
        metavar="WxH",
        help="image size; in view and serve the view's size (default 512x512)",
    )
    add_settings(g, RenderSettings, ("light_size", "precision", "background"))


def add_view_arguments(s) -> None:
    """Transfer function, value window, camera, light and illumination options."""
    s.add_argument(
        "--tf",
        default=None,
        metavar="PRESET|FILE.json",
        help=f"transfer function: {', '.join(PRESETS)}, a matplotlib colour-map name (viridis,"
        " magma, gray, ...: its colours with a linear opacity ramp) or a JSON file",
    )
    s.add_argument(
        "--window",
        type=parse_window,
        default=None,
        metavar="LO,HI|auto|full|PRESET",
        help="value window mapped onto the transfer function: auto (the default) is ct-bone's"
        " for CT in HU and otherwise starts above the histogram's background peak, full is"
        " the data range; presets: " + ", ".join(WINDOW_PRESETS),
    )
    camera = ("azimuth", "elevation", "distance", "fov", "projection", "up")
    add_settings(s, Camera, camera, unset=("up",))  # the command's default_up
    add_settings(s, DirectionalLight, ("direction",))
    add_settings(s, PointLight, ("position",), unset=("position",))  # None: a directional light
    add_settings(s, DirectionalLight, ("space", "ambient", "color"))  # both lights have them
    illumination = ("shadow_tint", "translucency", "shading", "diffuse", "specular", "shininess")
    add_settings(s, Illumination, illumination)


class _MeshAction(argparse.Action):
    """``--mesh FILE`` starts a mesh; ``--mesh-color`` etc. set a field of the last one."""

    def __call__(self, parser, namespace, values, option_string=None):
        meshes = list(getattr(namespace, "meshes", None) or [])
        if self.dest == "meshes":
            meshes.append({"path": values})
        elif not meshes:
            raise argparse.ArgumentError(self, "give --mesh FILE first; it applies to that mesh")
        else:
            meshes[-1][self.dest.removeprefix("mesh_")] = values
        namespace.meshes = meshes


def add_geometry_arguments(g) -> None:
    """Opaque meshes and the ground plane: ``--mesh FILE`` (repeatable) with ``--mesh-color``,
    ``--mesh-scale``, ``--mesh-rotate`` and ``--mesh-offset`` for the mesh just named, and
    ``--ground`` / ``--ground-color``."""
    g.add_argument(
        "--mesh",
        dest="meshes",
        action=_MeshAction,
        default=[],
        metavar="FILE",
        help="an opaque mesh (OBJ, PLY, STL) in the scene; repeat for more. The --mesh-*"
        " options that follow apply to it",
    )
    g.add_argument(
        "--mesh-color",
        dest="mesh_color",
        type=parse_colour,
        action=_MeshAction,
        metavar="R,G,B",
        help="the last --mesh's colour, 0..1 or 0..255 (default 0.8,0.8,0.8)",
    )
    g.add_argument(
        "--mesh-scale",
        dest="mesh_scale",
        type=float,
        action=_MeshAction,
        metavar="S",
        help="scale the last --mesh's coordinates by S (first)",
    )
    g.add_argument(
        "--mesh-rotate",
        dest="mesh_rotate",
        type=parse_vec3,
        action=_MeshAction,
        metavar="RX,RY,RZ",
        help="then rotate it by RX, RY, RZ degrees about x, y, z (in that order)",
    )
    g.add_argument(
        "--mesh-offset",
        dest="mesh_offset",
        type=parse_vec3,
        action=_MeshAction,
        metavar="X,Y,Z",
        help="then move it by X,Y,Z in the volume's frame (box centred at 0, largest side 1)",
    )
    g.add_argument(
        "--ground",
        action="store_true",
        help="a ground plane under the volume, perpendicular to the camera's up axis (--up)",
    )
    g.add_argument(
        "--ground-color",
        type=parse_colour,
        default=Ground.color,
        metavar="R,G,B",
        help="the ground's colour, 0..1 or 0..255",
    )


def meshes_from_args(args: argparse.Namespace) -> tuple[list[Mesh], Ground | None]:
    """Load the meshes of :func:`add_geometry_arguments` and build the ground (raises
    :class:`MsppError`)."""
    meshes = []
    for spec in getattr(args, "meshes", None) or []:
        transform = mesh_transform(
            spec.get("scale", 1.0),
            spec.get("offset", (0.0, 0.0, 0.0)),
            spec.get("rotate", (0, 0, 0)),
        )
        meshes.append(
            Mesh.load(spec["path"], color=spec.get("color", Mesh.color), transform=transform)
        )
    ground = Ground(color=args.ground_color) if getattr(args, "ground", False) else None
    return meshes, ground


def transfer_function(spec: str | None, default: str = "grayscale") -> TransferFunction:
    """A preset name, a colour-map name (:mod:`mspp.colormaps`) or a JSON file path."""
    if spec is None:
        return TransferFunction.preset(default)
    if spec in PRESETS:
        return TransferFunction.preset(spec)
    if spec.lower().endswith(".json") or os.sep in spec:
        return tfio.load(spec)
    return TransferFunction.preset(spec)  # raises with the list of presets


@dataclass
class View:
    """The view options turned into scene objects: the windowed volume, its transfer function,
    the camera, the light, the illumination and the opaque surfaces (what is drawn)."""

    volume: Volume
    tf: TransferFunction
    camera: Camera
    light: Light
    illumination: Illumination = field(default_factory=Illumination)
    meshes: list[Mesh] = field(default_factory=list)
    ground: Ground | None = None

    def render_kwargs(self) -> dict:
        """The keywords of :meth:`Renderer.render` besides the volume."""
        return dict(
            tf=self.tf,
            camera=self.camera,
            light=self.light,
            illumination=self.illumination,
            meshes=self.meshes,
            ground=self.ground,
        )


@dataclass
class Scene(View):
    """A :class:`View` and how to render it: everything a render needs, built from
    command-line arguments."""

    settings: RenderSettings = field(kw_only=True)
    size: tuple[int, int] = field(kw_only=True)


def light_from_args(args: argparse.Namespace) -> Light:
    """The light of :func:`add_view_arguments`: a :class:`PointLight` with ``--light-pos``,
    else a :class:`DirectionalLight` along ``--light-dir``."""
    if getattr(args, "light_pos", None) is None:
        return DirectionalLight(**settings_from_args(DirectionalLight, args))
    if tuple(args.light_dir) != DirectionalLight.direction:
        raise MsppError("give --light-dir (a directional light) or --light-pos, not both")
    kw = settings_from_args(PointLight, args)
    p = kw["position"]
    if max(abs(x) for x in p) > MAX_LIGHT_DISTANCE:
        direction = tuple(-x / max(abs(y) for y in p) for x in p)
        warnings.warn(
            f"--light-pos {','.join(f'{x:g}' for x in p)} lies more than"
            f" {MAX_LIGHT_DISTANCE:g} from the volume: lit as a directional light,"
            f" --light-dir {','.join(f'{x:.6g}' for x in direction)}",
            MsppWarning,
            stacklevel=2,
        )
        kw.pop("position")
        return DirectionalLight(**kw, direction=direction)
    return PointLight(**kw)


def _warn_if_invisible(volume: Volume, tf: TransferFunction) -> None:
    """Say so when nothing of the volume can show: every voxel NaN / Inf, or a constant volume
    whose one value the window and transfer function give no opacity."""
    if not volume.has_finite_values:
        warnings.warn(
            f"{volume.name}: every voxel is NaN or Inf; there is nothing to draw",
            MsppWarning,
            stacklevel=3,
        )
        return
    lo, hi = volume.value_range
    if lo != hi:
        return
    wlo, whi = volume.effective_window
    s = min(max((lo - wlo) / (whi - wlo), 0.0), 1.0)
    if np.interp(s, [p[0] for p in tf.opacity], [p[1] for p in tf.opacity]) == 0:
        warnings.warn(
            f"{volume.name} is constant ({lo:g}) and the window {wlo:g},{whi:g} gives that value"
            f" no opacity in transfer function {tf.name}: the image is empty",
            MsppWarning,
            stacklevel=3,
        )


def view_from_args(
    args: argparse.Namespace,
    volume: Volume,
    default_tf: str = "grayscale",
    default_up: str = "+y",
    default_window: str = "auto",
) -> View:
    """Validate the options of :func:`add_view_arguments` and build the scene objects
    (raises :class:`MsppError`).

    The window is ``--window``, else the data range an imported (ParaView) transfer function
    was made for, else ``default_window`` (:func:`mspp.windows.choose_window`, as the API
    chooses it).
    """
    tf = transfer_function(args.tf, default_tf)
    volume = volume.with_window(choose_window(volume, args.window, tf, default_window))
    _warn_if_invisible(volume, tf)
    camera = Camera(**{**settings_from_args(Camera, args), "up": args.up or default_up})
    light = light_from_args(args)
    illumination = Illumination(**settings_from_args(Illumination, args))
    meshes, ground = meshes_from_args(args)
    return View(volume, tf, camera, light, illumination, meshes, ground)


def scene_from_args(
    args: argparse.Namespace,
    volume: Volume,
    default_tf: str = "grayscale",
    default_up: str = "+y",
    default_window: str = "auto",
) -> Scene:
    """Validate the shared options and build the scene objects (raises :class:`MsppError`).

    The slices per pass are checked against the GPU by the renderer, which knows its colour
    attachments (:attr:`Renderer.max_targets`)."""
    settings = RenderSettings(**settings_from_args(RenderSettings, args))
    view = view_from_args(args, volume, default_tf, default_up, default_window)
    return Scene(**vars(view), settings=settings, size=args.size)
