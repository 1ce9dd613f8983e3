"""One browser's view of the served volume: its state, the messages its page sends, and which
frame it is owed next. No GL, no networking: the tests drive it directly.

Each connected page has its own :class:`Session` (its own camera, transfer function and
settings), made from the state the server was started with; the volumes are shared. Pointer
drags go through the window viewer's arithmetic (:mod:`mspp.viewer.controls`) and settings
through :func:`mspp.viewer.state.set_value`, but only the controls in :data:`CONTROLS` can be
set, and a transfer function only by name (:data:`TF_NAMES`): nothing a page sends names a
file, so the server reads only what it was started with.

Frames follow ParaView Web's and vtk.js RemoteView's image delivery: while the user drags (or
for :data:`WHEEL_SETTLE_S` after a wheel step) a preview at :data:`INTERACTIVE_RATIO` of the
size, with the viewer's preview quality (:meth:`~mspp.viewer.state.ViewerState.render_kwargs`),
as a JPEG of :data:`INTERACTIVE_QUALITY`; once still, the full frame as a PNG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..series import Series
from ..colormaps import BUILTIN
from ..errors import InputError, MsppError
from ..scene import PRESETS, TransferFunction, Volume
from ..viewer import controls
from ..viewer.state import DECLARED, ViewerState, get_value, set_value
from ..windows import WINDOW_PRESETS

INTERACTIVE_RATIO = 0.5
"""The preview's size as a fraction of the frame's (vtk.js RemoteView's ``interactiveRatio``):
a quarter of the pixels to render, encode and send while the user drags."""
INTERACTIVE_QUALITY = 60
"""The preview's JPEG quality (vtk.js RemoteView's ``interactiveQuality`` default)."""
WHEEL_SETTLE_S = 0.25
"""A wheel turn counts as interaction for this long: the still frame follows the last step."""
MAX_COORD = 1e6
"""Pointer coordinates and wheel deltas beyond this are refused (no real page sends them)."""

CONTROLS = (
    "method",
    "shadows",
    "light_volume",
    "tf",
    "window",
    "light_direction",
    "ambient",
    "translucency",
)
"""The values a page may set (:func:`~mspp.viewer.state.set_value` names), in the panel's
order: the main panel controls of ``mspp view``."""

TF_NAMES = (*PRESETS, *(n for n in BUILTIN if n != "grey"))
"""The transfer functions a page may choose, by name: the presets and the built-in colour
maps (the window viewer's list)."""
WINDOW_NAMES = ("auto", "full", *WINDOW_PRESETS)
"""The value windows a page may choose by name (or it sends ``[lo, hi]``)."""

BUTTONS = {0: "left", 1: "middle", 2: "right"}
"""DOM ``MouseEvent.button`` numbers."""


@dataclass(frozen=True)
class FrameJob:
    """What to render for a session: everything the render thread needs, none of it shared
    with the session's mutable state.

    Attributes
    ----------
    volume : Volume
        The frame of the series shown.
    size : (W, H)
        The image size (a preview's is :data:`INTERACTIVE_RATIO` of the session's).
    kwargs : dict
        Keywords of :meth:`mspp.Renderer.render` besides volume and size.
    preview : bool
        A frame drawn while the user interacts: JPEG, reduced.
    coarse : bool
        ``volume`` is a coarse pyramid level's (a preview of a volume that has one,
        :meth:`~mspp.viewer.state.ViewerState.frame_volume`): the render thread draws it on a
        renderer of its own, so neither level is uploaded again when a drag starts or ends.
    version, seq : int
        The session's state version and the last input message number (the page's ``seq``)
        the frame shows; the page measures latency from that message.
    """

    volume: Volume
    size: tuple[int, int]
    kwargs: dict
    preview: bool
    version: int
    seq: int
    coarse: bool = False

    @property
    def format(self) -> str:
        """``jpeg`` for a preview, ``png`` for a still frame."""
        return "jpeg" if self.preview else "png"


def _number(msg: dict, key: str, default: float | None = None) -> float:
    value = msg.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{key} must be a number, got {value!r}")
    if not math.isfinite(value) or abs(value) > MAX_COORD:
        raise InputError(f"{key} must be a finite number within +-{MAX_COORD:g}")
    return float(value)


@dataclass
class _Drag:
    button: str
    mods: frozenset[str]
    x: float
    y: float
    moved: bool = False


class Session:
    """One page's view.

    Parameters
    ----------
    state : ViewerState
        The state the server was started with; the session works on a copy (the volumes and
        scene objects are immutable and shared).
    size : (W, H)
        The still frame's size in pixels (the page's canvas).
    """

    def __init__(self, state: ViewerState, size: tuple[int, int]):
        frames = state.frames
        # a lazy series: the session's own reader of the same steps (each reads what it shows)
        frames = frames.with_window(frames.window) if isinstance(frames, Series) else list(frames)
        self.state = replace(state, frames=frames)
        self.size = (int(size[0]), int(size[1]))
        # a transfer function from a file the server was started with stays choosable by name
        self.tfs: dict[str, TransferFunction | None] = dict.fromkeys(TF_NAMES)
        self.tfs[state.tf.name] = state.tf
        self.drag: _Drag | None = None
        self.version = 0
        self.seq = 0
        self.wheel_until = -math.inf
        self.last: tuple[int, bool] | None = None  # (version, preview) of the last job

    # -- what the page is told -------------------------------------------------------------

    def controls(self) -> list[dict]:
        """The :data:`CONTROLS` as the page builds its widgets: name, label, kind, value and
        the choices or the range."""
        out = []
        for name in CONTROLS:
            if name == "tf":
                choices = list(self.tfs)
                out.append(
                    dict(name=name, label="transfer function", kind="choice", choices=choices)
                )
            elif name == "window":
                choices = list(WINDOW_NAMES)
                out.append(dict(name=name, label="window", kind="window", choices=choices))
            else:
                spec = DECLARED[name][1]
                c = dict(name=name, label=spec.ui_label, kind=spec.kind)
                if spec.kind == "choice":
                    c["choices"] = list(spec.choice_list())
                if spec.ui_range() is not None:
                    c["min"], c["max"] = spec.ui_range()
                out.append(c)
        values = self.values()
        for c in out:
            c["value"] = values[c["name"]]
        return out

    def values(self) -> dict:
        """The current value of each control, as JSON."""
        s = self.state
        out = {}
        for name in CONTROLS:
            if name == "tf":
                out[name] = s.tf.name
            elif name == "window":
                out[name] = [float(x) for x in s.window]
            else:
                value = get_value(s, name)
                out[name] = list(value) if isinstance(value, tuple) else value
        return out

    def describe(self) -> dict:
        """The ``hello`` message: the frame size, the series length and the controls."""
        return dict(
            type="hello",
            width=self.size[0],
            height=self.size[1],
            volume=self.state.frames[0].name,
            frames=len(self.state.frames),
            controls=self.controls(),
        )

    # -- what the page sends ---------------------------------------------------------------

    def handle(self, msg: object, now: float) -> dict | None:
        """Apply one message from the page; returns the reply to send (``state`` after a
        ``set``, ``error`` for a refused message) or None.

        Messages: ``pointer_down`` (``x``, ``y`` in frame pixels, ``button`` as the DOM
        numbers it, ``shift``, ``ctrl``), ``pointer_move`` (``x``, ``y``), ``pointer_up``,
        ``wheel`` (``dy``, the DOM's ``deltaY``: positive zooms out), ``key`` (``key``:
        ``r`` resets the view, ``ArrowLeft`` / ``ArrowRight`` step the series), ``set``
        (``name``, ``value``); each may carry ``seq``, a number the page gives its input
        messages. ``ack`` is the server's, not the session's.
        """
        try:
            if not isinstance(msg, dict):
                raise InputError("a message must be a JSON object")
            kind = msg.get("type")
            seq = msg.get("seq")
            if isinstance(seq, int) and not isinstance(seq, bool) and seq > self.seq:
                self.seq = seq
            changed = self._apply(kind, msg, now)
        except MsppError as exc:
            return dict(type="error", message=str(exc))
        if changed:
            self.version += 1
        if kind == "set":
            return dict(type="state", values=self.values())
        return None

    def _apply(self, kind, msg: dict, now: float) -> bool:
        """Apply a message; whether the frame changed."""
        s = self.state
        if kind == "pointer_down":
            button = BUTTONS.get(int(_number(msg, "button", 0)))
            if button is None:
                raise InputError("button must be 0, 1 or 2")
            mods = frozenset(m for m in ("shift", "ctrl") if msg.get(m) is True)
            self.drag = _Drag(button, mods, _number(msg, "x"), _number(msg, "y"))
            return False
        if kind == "pointer_move":
            x, y = _number(msg, "x"), _number(msg, "y")
            d = self.drag
            if d is None or (x, y) == (d.x, d.y):
                return False
            self._drag(d, x - d.x, y - d.y)
            d.x, d.y, d.moved = x, y, True
            return True
        if kind == "pointer_up":
            moved = self.drag is not None and self.drag.moved
            self.drag = None
            return moved  # the still frame replaces the preview
        if kind == "wheel":
            dy = _number(msg, "dy")
            s.camera = controls.zoom(s.camera, -dy / 100, s.volume.extents)
            self.wheel_until = now + WHEEL_SETTLE_S
            return True
        if kind == "key":
            key = msg.get("key")
            if key in ("r", "R"):
                s.reset_view()
            elif key in ("ArrowLeft", "ArrowRight") and len(s.frames) > 1:
                s.step_frame(-1 if key == "ArrowLeft" else 1)
            else:
                return False
            return True
        if kind == "set":
            self._set(msg.get("name"), msg.get("value"))
            return True
        raise InputError(f"unknown message type {kind!r}")

    def _drag(self, d: _Drag, dx: float, dy: float) -> None:
        """The window viewer's mapping: left orbits, shift / ctrl + left moves the light,
        right or middle pans."""
        controls.drag(self.state, d.button, d.mods, dx, dy, self.size[1])

    def _set(self, name, value) -> None:
        if name not in CONTROLS:
            raise InputError(f"a page can set {', '.join(CONTROLS)}, not {name!r}")
        if name == "tf":
            if not isinstance(value, str) or value not in self.tfs:
                raise InputError(f"transfer function must be one of {', '.join(self.tfs)}")
            value = self.tfs[value] or TransferFunction.preset(value)
        elif name == "window" and not (
            (isinstance(value, str) and value in WINDOW_NAMES)
            or (isinstance(value, list) and len(value) == 2)
        ):
            raise InputError(f"window must be [lo, hi] or one of {', '.join(WINDOW_NAMES)}")
        elif isinstance(value, str) and len(value) > 100:
            raise InputError(f"{name}: value too long")
        set_value(self.state, name, value)

    # -- what the page is owed ---------------------------------------------------------------

    def interacting(self, now: float) -> bool:
        """A drag that moved, or a wheel turn within :data:`WHEEL_SETTLE_S`."""
        return (self.drag is not None and self.drag.moved) or now < self.wheel_until

    def settles_in(self, now: float) -> float | None:
        """Seconds until a wheel interaction ends and the still frame is owed (None: no
        wheel interaction under way)."""
        return self.wheel_until - now if now < self.wheel_until else None

    def next_job(self, now: float) -> FrameJob | None:
        """The frame the page is owed, or None when it has the latest.

        Called when the page has room for a frame: whatever changed since the last job, only
        the state now is drawn (latest wins; the states in between are never rendered).
        """
        preview = self.interacting(now)
        key = (self.version, preview)
        if key == self.last:
            return None
        self.last = key
        s = self.state
        size = self.size
        if preview:
            size = tuple(max(1, round(x * INTERACTIVE_RATIO)) for x in self.size)
        return FrameJob(
            volume=s.frame_volume(preview),
            coarse=preview and bool(s.previews),
            size=size,  # type: ignore[arg-type]
            # the preview's light buffer: the viewer's; the overlays drawn over the frame
            kwargs={**s.render_kwargs(preview, self.size), "overlays": s.overlays},
            preview=preview,
            version=self.version,
            seq=self.seq,
        )
