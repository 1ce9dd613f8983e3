"""The viewer's state: the scene dataclasses plus what the window shows, with no GL objects.

The panel, the mouse, the script player and the notebook widget all change the state through
:func:`set_value` (or the functions of :mod:`.controls`), so a scripted ``set`` event and a panel
click take the same path and the same validation. The names :func:`set_value` takes for the
scene's settings are those their declarations give (:mod:`mspp.settings`: ``slices``,
``translucency``, ``light_color``, ...), one for every declared setting of the render
settings, the illumination, the camera and the light (:data:`DECLARED`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from .. import tfio
from ..errors import InputError
from ..mesh import Ground, Mesh
from ..methods import METHODS
from ..scene import (
    Camera,
    DirectionalLight,
    Illumination,
    Light,
    PointLight,
    RenderSettings,
    TransferFunction,
    Volume,
)
from ..options import transfer_function
from ..series import Series
from ..settings import AUTO, Setting, specs
from ..windows import WINDOW_PRESETS, resolve_window
from .layout import PANEL_MAX, PANEL_MIN, PANEL_WIDTH

MIN_PREVIEW_SLICES = 16


@dataclass
class ViewerState:
    """Everything a frame depends on besides the GPU.

    Attributes
    ----------
    frames : list of Volume or Series
        The volume, or the frames of a time series (same dims), each with the value window; a
        :class:`mspp.series.Series` is read a step at a time (a long series in flat memory).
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
    play_rate : float
        Steps per second it plays at (``set play_rate``; :class:`~.series.Playback`).
    preview_divisor : int
        Progressive quality: while the user drags, ``settings.slices // preview_divisor``
        slices (at least 16; for ``"auto"`` slices, the quality over ``preview_divisor``) and
        a quarter of the light buffer's resolution; full quality when idle.
    show_panel, show_help : bool
        The imgui panel and the keyboard help overlay.
    panel_collapsed : bool
        The panel collapsed to its title bar (its arrow, or ``set panel_collapsed``).
    panel_width : int
        The panel's width, window pixels, when open (its left edge drags it,
        :mod:`.layout`).
    show_crop_box : bool
        The crop box widget: the crop box's edges and a handle on each face, which a left drag
        moves (:mod:`.cropbox`).
    overlays : tuple of str
        The overlays drawn over the view (:data:`mspp.overlays.OVERLAYS` names: colour bar,
        scale bar, orientation marker); ``set overlays`` takes a list or a comma list.
    max_targets : int, optional
        The GPU's colour attachments (:attr:`mspp.Renderer.max_targets`), set by whoever owns
        the renderer; while ``None``, slices per pass are checked by the renderer only.
    previews : list of Volume
        A coarse level of a multiscale pyramid of each frame (:mod:`mspp.pyramid`), or none:
        interaction frames draw from it, still frames from :attr:`frames`
        (:meth:`frame_volume`).
    levels_drawn : dict of str to int
        Frames drawn from the ``coarse`` level and from the ``full`` resolution.

    The light volume (``settings.light_volume``, :mod:`mspp.lightvolume`) is on while the light
    is fixed to the volume (``light_space`` world: at the start, and whenever the light space
    is set), so an orbit costs eye passes only; the panel's checkbox turns it off or on. While
    the light, the transfer function, the window or the clipping changes, preview frames build
    a light volume of half the resolution (twice the divisor), and the next full-quality frame
    the full one; a camera move alone keeps the full one.
    """

    frames: Sequence[Volume]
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
    play_rate: float = 10.0
    preview_divisor: int = 4
    show_panel: bool = True
    show_help: bool = False
    panel_collapsed: bool = False
    panel_width: int = PANEL_WIDTH
    show_crop_box: bool = False
    overlays: tuple[str, ...] = ()
    max_targets: int | None = None
    previews: list[Volume] = field(default_factory=list)
    levels_drawn: dict[str, int] = field(default_factory=lambda: {"coarse": 0, "full": 0})
    _light_still: tuple | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if getattr(self.light, "space", "view") == "world" and not self.settings.light_volume:
            self.settings = replace(self.settings, light_volume=True)
        if not self.frames:
            raise InputError("the viewer needs at least one volume")
        dims = self.frames[0].dims
        for p in self.previews:  # a coarse level of the same box (within a voxel of it)
            ext, want = p.extents, self.frames[0].extents
            if abs(ext - want).max() > 1.0 / min(p.dims) + 1e-6:
                raise InputError(
                    f"the preview {p.name} ({'x'.join(map(str, p.dims))}, box"
                    f" {', '.join(f'{e:.3f}' for e in ext)}) is not a level of"
                    f" {self.frames[0].name} (box {', '.join(f'{e:.3f}' for e in want)})"
                )
        for v in self.frames[1:] if isinstance(self.frames, list) else ():  # a Series: on read
            if v.dims != dims:
                raise InputError(
                    f"time series frames must have the same dims: {self.frames[0].name} is"
                    f" {'x'.join(map(str, dims))}, {v.name} is {'x'.join(map(str, v.dims))}"
                )

    @property
    def volume(self) -> Volume:
        """The frame shown."""
        return self.frames[self.frame]

    def frame_volume(self, preview: bool) -> Volume:
        """The volume a frame draws: an interaction (``preview``) frame the coarse level of
        the frame shown where there is one (with the full volume's window), else the frame
        shown at full resolution; counted in :attr:`levels_drawn`."""
        if preview and self.previews:
            i = self.frame % len(self.previews)
            v = self.previews[i]
            if v.window != self.window:
                v = self.previews[i] = v.with_window(self.window)
            self.levels_drawn["coarse"] += 1
            return v
        self.levels_drawn["full"] += 1
        return self.volume

    @property
    def window(self) -> tuple[float, float]:
        """The value window mapped onto the transfer function."""
        return self.frames[0].effective_window

    def check_settings(self, settings: RenderSettings | None = None) -> None:
        """:class:`InputError` if the slices per pass of ``settings`` (default: the state's) are
        more than the method takes on this GPU (unchecked while :attr:`max_targets` is
        unknown)."""
        s = settings or self.settings
        if self.max_targets is not None and s.slices_per_pass != AUTO:
            m = METHODS[s.method]
            m.check(s.slices_per_pass, self.max_targets, s.shadows and m.casts_shadows)

    def preview_slices(self) -> int | str:
        """Slices for a frame drawn while the user drags (``"auto"`` stays ``"auto"``: its
        quality is divided instead, :meth:`render_kwargs`)."""
        s = self.settings.slices
        if s == AUTO:
            return AUTO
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

    def render_kwargs(self, preview: bool, size: Sequence[int] = (512, 512)) -> dict:
        """Keywords for :meth:`mspp.Renderer.render` (besides volume and size; ``size``, the
        image's, sets the preview's light buffer when the light size is ``"auto"``)."""
        s = self.settings
        settings = {name: getattr(s, name) for name in specs(RenderSettings)}
        if preview:
            settings["slices"] = self.preview_slices()
            if s.slices == AUTO:  # the planner keeps at least 16 (AUTO_SLICES_MIN)
                lo = specs(RenderSettings)["quality"].lo
                settings["quality"] = max(lo, s.quality / self.preview_divisor)
            # a quarter of the light buffer too: the light passes are half the frame's cost
            # (Engine, 512x512, 64 slices on llvmpipe: 147 ms at 512^2, 64 ms at 128^2)
            settings["light_size"] = max(64, s.light_size_for(size) // 4)
        light = self._light_key()
        if not preview:
            self._light_still = light
        elif s.light_volume and light != self._light_still:  # progressive: a coarser one
            hi = int(specs(RenderSettings)["light_volume_divisor"].hi)
            settings["light_volume_divisor"] = min(hi, 2 * s.light_volume_divisor)
        return dict(
            tf=self.tf,
            camera=self.camera,
            light=self.light,
            illumination=self.illumination,
            meshes=self.meshes,
            ground=self.ground,
            **settings,
        )

    def _light_key(self) -> tuple:
        """What the light volume depends on in the state (a light fixed to the camera: the
        camera too)."""
        s = self.settings
        camera = self.camera if getattr(self.light, "space", "view") == "view" else None
        return (
            self.frame,
            self.window,
            self.tf,
            self.light,
            camera,
            self.illumination.translucency,
            s.crop,
            s.clip_planes,
            s.light_volume_divisor,
            s.precision,
        )

    def overlay_key(self, size: Sequence[int]) -> tuple:
        """What the overlays of a frame of ``size`` depend on (their layer is drawn again only
        when this changes)."""
        v = self.volume
        return (self.overlays, self.tf, self.camera, self.window, tuple(size), id(v.data))

    def overlay_layer(self, size: Sequence[int]):
        """The overlays over a frame of ``size`` ``(W, H)``: a straight-alpha RGBA layer
        (:func:`mspp.overlays.layer`)."""
        from ..overlays import layer

        return layer(size, self.volume, self.tf, self.camera, self.overlays)

    def step_frame(self, delta: int) -> None:
        """Show the frame ``delta`` later (wrapping round)."""
        self.frame = (self.frame + delta) % len(self.frames)

    def reset_view(self) -> None:
        """Back to the camera the viewer started with."""
        self.camera = self.home


def _window(state: ViewerState, value) -> None:
    spec = value if isinstance(value, str) else tuple(float(x) for x in value)
    if isinstance(spec, str) and spec not in ("auto", "full", *WINDOW_PRESETS):
        raise InputError(f"window must be LO,HI, auto, full or a preset, got {spec!r}")
    window = resolve_window(spec, state.frames[0])
    if isinstance(state.frames, Series):
        state.frames = state.frames.with_window(window)
    else:
        state.frames = [v.with_window(window) for v in state.frames]


def _tf(state: ViewerState, value) -> None:
    if isinstance(value, TransferFunction):
        state.tf = value
    elif isinstance(value, dict):
        state.tf = tfio.from_dict(value)
    else:  # a preset, a colour-map name or a JSON file, as --tf takes it
        state.tf = transfer_function(value)


SCENE_OBJECTS: dict[str, tuple[type, ...]] = {
    "settings": (RenderSettings,),
    "illumination": (Illumination,),
    "camera": (Camera,),
    "light": (DirectionalLight, PointLight),
}
"""The state's scene objects whose declared settings :func:`set_value` changes, and their
types."""


def _declared() -> dict[str, tuple[str, Setting]]:
    out: dict[str, tuple[str, Setting]] = {}
    for attr, classes in SCENE_OBJECTS.items():
        for cls in classes:
            for spec in specs(cls).values():
                known = out.setdefault(spec.set_key, (attr, spec))
                if (known[0], known[1].name) != (attr, spec.name):
                    raise TypeError(f"two settings are declared as {spec.set_key!r}")
    return out


DECLARED = _declared()
"""The declared settings by their ``set`` name: the state attribute that holds each and its
declaration."""


def _convert(spec: Setting, value):
    """A value from a script or a UI in the setting's type (the declaration checks it)."""
    if value is None:
        return None
    if spec.kind in ("colour", "vec3") and isinstance(value, str):
        import argparse

        from ..options import parse_colour, parse_vec3

        try:
            return (parse_colour if spec.kind == "colour" else parse_vec3)(value)
        except argparse.ArgumentTypeError as exc:
            raise InputError(f"{spec.set_key}: {exc}") from None
    if spec.auto and value == AUTO:
        return AUTO
    if spec.kind in ("box", "planes") and isinstance(value, str):
        import argparse

        from ..options import parse_box, parse_plane

        try:
            if spec.kind == "box":
                return parse_box(value, spec.set_key)
            return tuple(parse_plane(p, spec.set_key) for p in value.split())
        except argparse.ArgumentTypeError as exc:
            raise InputError(f"{spec.set_key}: {exc}") from None
    convert = {"int": int, "float": float, "bool": bool, "choice": str}.get(spec.kind)
    return value if convert is None else convert(value)


def _declared_setter(attr: str, spec: Setting):
    def apply(state: ViewerState, value) -> None:
        obj = getattr(state, attr)
        if spec.name not in specs(type(obj)):
            raise InputError(f"{spec.set_key} does not apply to a {type(obj).__name__}")
        obj = replace(obj, **{spec.name: _convert(spec, value)})
        if attr == "settings":
            state.check_settings(obj)
        setattr(state, attr, obj)

    return apply


def get_value(state: ViewerState, name: str):
    """The current value of the declared setting ``name`` (a :data:`DECLARED` name)."""
    attr, spec = DECLARED[name]
    return getattr(getattr(state, attr), spec.name)


def _frame(state: ViewerState, value) -> None:
    i = int(value)
    if not 0 <= i < len(state.frames):
        raise InputError(f"frame must be in 0..{len(state.frames) - 1}, got {i}")
    state.frame = i


def _playing(state: ViewerState, value) -> None:
    state.playing = bool(value)


def _play_rate(state: ViewerState, value) -> None:
    from .series import check_rate

    state.play_rate = check_rate(value)


def _crop_box(state: ViewerState, value) -> None:
    state.show_crop_box = bool(value)


def _overlays(state: ViewerState, value) -> None:
    from ..overlays import parse_overlays

    state.overlays = parse_overlays(value)


def _panel(state: ViewerState, value) -> None:
    state.show_panel = bool(value)


def _panel_collapsed(state: ViewerState, value) -> None:
    state.panel_collapsed = bool(value)


def _panel_width(state: ViewerState, value) -> None:
    w = int(value)
    if not PANEL_MIN <= w <= PANEL_MAX:
        raise InputError(f"panel_width must be in {PANEL_MIN}..{PANEL_MAX} pixels, got {w}")
    state.panel_width = w


SETTERS = {
    **{name: _declared_setter(attr, spec) for name, (attr, spec) in DECLARED.items()},
    "window": _window,
    "tf": _tf,
    "frame": _frame,
    "playing": _playing,
    "play_rate": _play_rate,
    "crop_box": _crop_box,
    "overlays": _overlays,
    "panel": _panel,
    "panel_collapsed": _panel_collapsed,
    "panel_width": _panel_width,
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
    if name == "light_space":  # the light volume while the light is fixed to the volume
        world = getattr(state.light, "space", "view") == "world"
        state.settings = replace(state.settings, light_volume=world)
