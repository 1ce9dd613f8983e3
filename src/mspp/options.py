"""Command-line options shared by every command that reads or draws a volume.

Declared once (``add_*_arguments``) and turned into scene objects once (``load_from_args``,
``view_from_args``, ``scene_from_args``), so ``render``, ``compare``, ``demo``, ``view`` and
``bench`` take the same flags with the same meaning. Value parsers raise
``argparse.ArgumentTypeError`` with a message a user understands.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass, field

import numpy as np

from . import tfio
from .errors import MsppError
from .io import DTYPES, FORMATS, ReadOptions, load
from .mesh import Ground, Mesh, mesh_transform
from .methods import METHODS
from .scene import (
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
from .windows import WINDOW_PRESETS, resolve_window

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


def positive_int(lo: int, hi: int, what: str):
    """An argparse type: an integer in ``lo..hi``, with ``what`` named in the message."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{what} must be in {lo}..{hi}, got {v}")
        return v

    return parse


# -- shared input options --------------------------------------------------------------------

DEFAULTS = RenderSettings()


def add_input_arguments(p: argparse.ArgumentParser, series: bool = False) -> None:
    """The input options shared by every command that reads a volume (render, info, view).

    ``series``: ``INPUT [INPUT ...]`` (``view``'s time series) instead of one ``INPUT``.
    """
    p.add_argument(
        "input",
        metavar="INPUT",
        nargs="+" if series else None,
        help="volume file or folder (NRRD, NIfTI, DICOM folder, TIFF, raw, NumPy, VTK, SLC)"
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
    g.add_argument(
        "--max-memory",
        type=positive_int(1, 1 << 20, "--max-memory"),
        default=None,
        metavar="MIB",
        help=f"volume texture budget; larger volumes are downsampled"
        f" (default {DEFAULTS.max_volume_mib} MiB)",
    )


def load_from_args(args: argparse.Namespace) -> Volume:
    """Read ``args.input`` with the shared input options (raises :class:`MsppError`)."""
    options = ReadOptions(
        dims=args.dims,
        dtype=args.dtype,
        endian=args.endian,
        header_bytes=args.header_bytes,
        spacing=args.spacing,
    )
    mib = args.max_memory
    return load(
        args.input,
        options,
        format=args.format,
        max_size=args.max_size,
        max_bytes=None if mib is None else mib * 2**20,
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
    add_geometry_arguments(p.add_argument_group("geometry"))


def add_method_arguments(g) -> None:
    """``--method``, ``--slices``, ``--slices-per-pass`` and ``--no-shadows``."""
    g.add_argument(
        "--method",
        choices=list(METHODS),
        default=DEFAULTS.method,
        help=f"rendering method (default {DEFAULTS.method})",
    )
    g.add_argument(
        "--slices",
        type=positive_int(1, 8192, "--slices"),
        default=DEFAULTS.slices,
        metavar="N",
        help=f"number of slices (default {DEFAULTS.slices})",
    )
    g.add_argument(
        "--slices-per-pass",
        type=positive_int(1, 64, "--slices-per-pass"),
        default=DEFAULTS.slices_per_pass,
        metavar="n",
        help=f"MSPP slices per pass: 1..8 with shadows (one colour attachment per slice), up to"
        f" 64 without (default {DEFAULTS.slices_per_pass})",
    )
    g.add_argument("--no-shadows", action="store_true", help="turn volume shadows off")
    g.add_argument(
        "--early-termination",
        type=float,
        default=DEFAULTS.early_termination,
        metavar="A",
        help="mspp-fused: stop a ray at this eye opacity, 0.5..1, 1 = off "
        f"(default {DEFAULTS.early_termination})",
    )
    g.add_argument(
        "--no-empty-skip",
        action="store_true",
        help="mspp-fused: do not skip blocks where the transfer function is zero",
    )


def add_image_arguments(g) -> None:
    """``--size``, ``--light-size``, ``--precision`` and ``--background``."""
    g.add_argument(
        "--size",
        type=parse_size,
        default=(512, 512),
        metavar="WxH",
        help="image size (default 512x512)",
    )
    g.add_argument(
        "--light-size",
        type=positive_int(8, 8192, "--light-size"),
        default=DEFAULTS.light_size,
        metavar="R",
        help=f"light buffer resolution R x R (default {DEFAULTS.light_size})",
    )
    g.add_argument(
        "--precision",
        choices=("float32", "float16"),
        default=DEFAULTS.precision,
        help="eye/light buffer format (default float32)",
    )
    g.add_argument(
        "--background",
        type=parse_colour,
        default=DEFAULTS.background,
        metavar="R,G,B",
        help="background colour, 0..1 or 0..255",
    )


def add_view_arguments(s) -> None:
    """Transfer function, value window, camera and light options."""
    s.add_argument(
        "--tf",
        default=None,
        metavar="PRESET|FILE.json",
        help=f"transfer function: {', '.join(PRESETS)} or a JSON file",
    )
    s.add_argument(
        "--window",
        type=parse_window,
        default=None,
        metavar="LO,HI|auto|full|PRESET",
        help="value window mapped onto the transfer function: auto (default for render) starts"
        " above the histogram's background peak, full is the data range; presets: "
        + ", ".join(WINDOW_PRESETS),
    )
    s.add_argument("--azimuth", type=float, default=Camera.azimuth, metavar="DEG")
    s.add_argument("--elevation", type=float, default=Camera.elevation, metavar="DEG")
    s.add_argument("--distance", type=float, default=None, help="eye distance (default: fit)")
    s.add_argument("--fov", type=float, default=Camera.fov, metavar="DEG")
    s.add_argument("--orthographic", action="store_true", help="orthographic projection")
    s.add_argument(
        "--up",
        choices=("+y", "-y", "+z", "-z", "+x", "-x"),
        default=None,
        help="world axis shown upwards (default +y; the demo uses -z, as VTK does for headsq)",
    )
    s.add_argument(
        "--light-dir",
        type=parse_vec3,
        default=DirectionalLight.direction,
        metavar="X,Y,Z",
        help="direction the light travels, in camera space (x right, y up, z towards"
        " the viewer; default 1,-1,-1: from the upper left front)",
    )
    s.add_argument(
        "--light-pos",
        type=parse_vec3,
        default=None,
        metavar="X,Y,Z",
        help="a point light at this position instead of --light-dir's directional light, in"
        " the frame of --light-space (view: camera axes about the orbit centre; world: the"
        " volume's box, centred at 0 with largest side 1); it must lie outside the box's"
        " bounding sphere",
    )
    s.add_argument(
        "--light-space",
        choices=("view", "world"),
        default="view",
        help="frame of --light-dir / --light-pos (default view: the light turns with the camera)",
    )
    s.add_argument(
        "--ambient",
        type=float,
        default=DirectionalLight.ambient,
        help=f"unshadowed light fraction 0..1 (default {DirectionalLight.ambient})",
    )
    s.add_argument(
        "--light-color",
        type=parse_colour,
        default=DirectionalLight.color,
        metavar="R,G,B",
        help="light colour, 0..1 or 0..255 (default white)",
    )
    il = Illumination()
    s.add_argument(
        "--shadow-tint",
        type=parse_colour,
        default=il.shadow_tint,
        metavar="R,G,B",
        help="the medium's transmitted colour: shadows take it (default white: grey shadows)",
    )
    s.add_argument(
        "--translucency",
        type=float,
        default=il.translucency,
        metavar="F",
        help="soft shadows / forward scattering, 0 (hard) .. 1 (default 0)",
    )
    s.add_argument(
        "--shading",
        choices=("none", "phong"),
        default=il.shading,
        help="local shading: gradient Blinn-Phong times the volume shadow (default none)",
    )
    s.add_argument("--diffuse", type=float, default=il.diffuse, help="Phong diffuse weight")
    s.add_argument("--specular", type=float, default=il.specular, help="Phong specular weight")
    s.add_argument("--shininess", type=float, default=il.shininess, help="Phong exponent")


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
    """A preset name or a JSON file path."""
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
    common = dict(color=args.light_color, ambient=args.ambient, space=args.light_space)
    if getattr(args, "light_pos", None) is None:
        return DirectionalLight(direction=args.light_dir, **common)
    if tuple(args.light_dir) != DirectionalLight.direction:
        raise MsppError("give --light-dir (a directional light) or --light-pos, not both")
    return PointLight(position=args.light_pos, **common)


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
    was made for, else ``default_window``.
    """
    tf = transfer_function(args.tf, default_tf)
    if args.window is not None:
        window = resolve_window(args.window, volume)
    elif tf.data_range is not None:
        window = tf.data_range
    else:
        window = resolve_window(default_window, volume)
    volume = volume.with_window(window)
    camera = Camera(
        azimuth=args.azimuth,
        elevation=args.elevation,
        distance=args.distance,
        fov=args.fov,
        projection="orthographic" if args.orthographic else "perspective",
        up=args.up or default_up,
    )
    light = light_from_args(args)
    illumination = Illumination(
        translucency=args.translucency,
        shadow_tint=args.shadow_tint,
        shading=args.shading,
        diffuse=args.diffuse,
        specular=args.specular,
        shininess=args.shininess,
    )
    meshes, ground = meshes_from_args(args)
    return View(volume, tf, camera, light, illumination, meshes, ground)


def scene_from_args(
    args: argparse.Namespace,
    volume: Volume,
    default_tf: str = "grayscale",
    default_up: str = "+y",
    default_window: str = "auto",
) -> Scene:
    """Validate the shared options and build the scene objects (raises :class:`MsppError`)."""
    mib = getattr(args, "max_memory", None)
    settings = RenderSettings(
        method=args.method,
        slices=args.slices,
        slices_per_pass=args.slices_per_pass,
        shadows=not args.no_shadows,
        light_size=args.light_size,
        precision=args.precision,
        background=args.background,
        early_termination=args.early_termination,
        skip_empty=not args.no_empty_skip,
        max_volume_mib=mib or DEFAULTS.max_volume_mib,
    )
    METHODS[settings.method].check(settings.slices_per_pass, 8, settings.shadows)
    view = view_from_args(args, volume, default_tf, default_up, default_window)
    return Scene(**vars(view), settings=settings, size=args.size)
