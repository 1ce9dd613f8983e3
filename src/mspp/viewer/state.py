"""The viewer's state: the scene dataclasses plus what the window shows, with no GL objects.

The panel, the mouse, the script player and the notebook widget all change the state through
:func:`set_value` (or the functions of :mod:`.controls`), so a scripted ``set`` event and a panel
click take the same path and the same validation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from .. import tfio
from ..errors import InputError
from ..mesh import Ground, Mesh
from ..methods import METHODS
from ..scene import (
    PRESETS,
    Camera,
    Illumination,
    Light,
    RenderSettings,
    TransferFunction,
    Volume,
)
from ..windows import WINDOW_PRESETS, resolve_window

MIN_PREVIEW_SLICES = 16


@dataclass
class ViewerState:
    """Everything a frame depends on besides the GPU.

    Attributes
    ----------
    frames : list of Volume
        The volume, or the frames of a time series (same dims), each with the value window.
    tf, camera, light, illumination, settings
        The scene, as :meth:`mspp.Renderer.render` takes it.
    home : Camera
        The camera that *reset view* returns to.
    meshes, ground : optional
        Opaque meshes and the ground plane in the scene (:meth:`mspp.Renderer.render`).
    frame : int
        The time-series frame shown.
    playing : bool
        Whether the time series advances.
    preview_divisor : int
        Progressive quality: while the user drags, ``settings.slices // preview_divisor``
        slices (at least 16) and a quarter of the light buffer's resolution; full quality
        when idle.
    show_panel, show_help : bool
        The imgui panel and the keyboard help overlay.
    """

    frames: list[Volume]
    tf: TransferFunction
    camera: Camera
    light: Light
    illumination: Illumination
    settings: RenderSettings
    home: Camera = field(default_factory=Camera)
    meshes: tuple[Mesh, ...] = ()
    ground: Ground | None = None
    frame: int = 0
    playing: bool = False
    preview_divisor: int = 4
    show_panel: bool = True
    show_help: bool = False

    def __post_init__(self) -> None:
        if not self.frames:
            raise InputError("the viewer needs at least one volume")
        dims = self.frames[0].dims
        for v in self.frames[1:]:
            if v.dims != dims:
                raise InputError(
                    f"time series frames must have the same dims: {self.frames[0].name} is"
                    f" {'x'.join(map(str, dims))}, {v.name} is {'x'.join(map(str, v.dims))}"
                )

    @property
    def volume(self) -> Volume:
        """The frame shown."""
        return self.frames[self.frame]

    @property
    def window(self) -> tuple[float, float]:
        """The value window mapped onto the transfer function."""
        return self.frames[0].effective_window

    def preview_slices(self) -> int:
        """Slices for a frame drawn while the user drags."""
        s = self.settings.slices
        return min(s, max(MIN_PREVIEW_SLICES, s // self.preview_divisor))

    def render_key(self, preview: bool) -> tuple:
        """What a frame depends on: a new frame is rendered only when this changes."""
        return (
            self.frame,
            self.window,
            self.tf,
            self.camera,
            self.light,
            self.illumination,
            self.settings,
            preview,
            tuple(self.meshes),
            self.ground,
        )

    def render_kwargs(self, preview: bool) -> dict:
        """Keywords for :meth:`mspp.Renderer.render` (besides volume and size)."""
        s = self.settings
        return dict(
            tf=self.tf,
            camera=self.camera,
            light=self.light,
            illumination=self.illumination,
            method=s.method,
            slices=self.preview_slices() if preview else s.slices,
            # a quarter of the light buffer too: the light passes are half the frame's cost
            # (Engine, 512x512, 64 slices on llvmpipe: 147 ms at 512^2, 64 ms at 128^2)
            light_size=max(64, s.light_size // 4) if preview else s.light_size,
            slices_per_pass=s.slices_per_pass,
            shadows=s.shadows,
            background=s.background,
            meshes=self.meshes,
            ground=self.ground,
        )

    def step_frame(self, delta: int) -> None:
        """Show the frame ``delta`` later (wrapping round)."""
        self.frame = (self.frame + delta) % len(self.frames)

    def reset_view(self) -> None:
        """Back to the camera the viewer started with."""
        self.camera = self.home


def _colour(value) -> tuple[float, float, float]:
    if isinstance(value, str):
        from ..options import parse_colour

        value = parse_colour(value)
    return tuple(float(x) for x in value)  # type: ignore[return-value]


def _window(state: ViewerState, value) -> None:
    spec = value if isinstance(value, str) else tuple(float(x) for x in value)
    if isinstance(spec, str) and spec not in ("auto", "full", *WINDOW_PRESETS):
        raise InputError(f"window must be LO,HI, auto, full or a preset, got {spec!r}")
    window = resolve_window(spec, state.frames[0])
    state.frames = [v.with_window(window) for v in state.frames]


def _tf(state: ViewerState, value) -> None:
    if isinstance(value, TransferFunction):
        state.tf = value
    elif isinstance(value, dict):
        state.tf = tfio.from_dict(value)
    elif value in PRESETS:
        state.tf = TransferFunction.preset(value)
    else:
        state.tf = tfio.load(value)


def _settings(**changes):
    def apply(state: ViewerState, value) -> None:
        (name,) = changes
        s = replace(state.settings, **{name: changes[name](value)})
        m = METHODS.get(s.method)
        if m is None:
            raise InputError(f"unknown method {s.method!r}; choose from {', '.join(METHODS)}")
        m.check(s.slices_per_pass, 8, s.shadows and m.casts_shadows)
        state.settings = s

    return apply


def _illum(name: str, conv):
    def apply(state: ViewerState, value) -> None:
        state.illumination = replace(state.illumination, **{name: conv(value)})

    return apply


def _light(name: str, conv):
    def apply(state: ViewerState, value) -> None:
        state.light = replace(state.light, **{name: conv(value)})

    return apply


def _camera(name: str, conv):
    def apply(state: ViewerState, value) -> None:
        state.camera = replace(state.camera, **{name: conv(value)})

    return apply


def _frame(state: ViewerState, value) -> None:
    i = int(value)
    if not 0 <= i < len(state.frames):
        raise InputError(f"frame must be in 0..{len(state.frames) - 1}, got {i}")
    state.frame = i


def _playing(state: ViewerState, value) -> None:
    state.playing = bool(value)


SETTERS = {
    "method": _settings(method=str),
    "slices": _settings(slices=int),
    "slices_per_pass": _settings(slices_per_pass=int),
    "shadows": _settings(shadows=bool),
    "background": _settings(background=_colour),
    "translucency": _illum("translucency", float),
    "shading": _illum("shading", str),
    "shadow_tint": _illum("shadow_tint", _colour),
    "light_color": _light("color", _colour),
    "light_direction": _light("direction", lambda v: tuple(float(x) for x in v)),
    "ambient": _light("ambient", float),
    "azimuth": _camera("azimuth", float),
    "elevation": _camera("elevation", float),
    "window": _window,
    "tf": _tf,
    "frame": _frame,
    "playing": _playing,
}
"""The values :func:`set_value` (the panel, the script's ``set`` event) can change."""


def set_value(state: ViewerState, name: str, value: object | Sequence[float]) -> None:
    """Change one value of the state, validated as the dataclasses validate it.

    Raises
    ------
    InputError
        An unknown name or a value the scene objects refuse.
    """
    setter = SETTERS.get(name)
    if setter is None:
        raise InputError(f"unknown viewer value {name!r}; known: {', '.join(SETTERS)}")
    try:
        setter(state, value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"bad value for {name}: {value!r} ({exc})") from None
