"""The imgui panel of ``mspp view``: the frame rates, render settings, illumination, value
window, transfer function, time series, clipping, statistics and the frame-time graph; and the
keyboard help overlay.

The panel is docked at the window's right edge at the full height (:mod:`.layout`): its left
edge drags its width, its title bar's arrow collapses it, TAB hides it; the view beside it is
laid out to leave it room. Every change goes through :func:`.state.set_value` (or the transfer
function editor's edit functions), as the script's ``set`` events do; a refused value shows its
message in the panel. The render and illumination settings it shows (:data:`SHOWN`) are drawn
from their declarations (:mod:`mspp.settings`): the widget from the setting's kind
(:data:`WIDGETS`), the label and a slider's range from the declaration, the slices per pass up
to what the method takes on this GPU (disabled for a method that draws one slice per pass).
Labels keep a column of their own, as wide as the longest, so none is cut.
"""

from __future__ import annotations

import warnings

import numpy as np
from imgui_bundle import imgui

from ..errors import MsppError, MsppWarning
from ..methods import METHODS
from ..colormaps import BUILTIN
from ..scene import FULL_BOX, MAX_CLIP_PLANES, PRESETS, TransferFunction
from ..windows import WINDOW_PRESETS, resolve_window
from ..settings import AUTO, Setting
from .cropbox import MIN_SIZE
from .layout import PANEL_MAX, PANEL_MIN
from .state import DECLARED, get_value, set_value
from .tfeditor import TFEditor

HELP = """mouse (over the view)
  left drag          orbit
  right/middle drag  pan
  wheel              zoom
  shift + left drag  move the light
  left drag a handle move a face of the crop box (B)
panel
  drag its left edge to widen it, its arrow collapses it
keys
  R      reset view
  B      show / hide the crop box widget
  S, P   screenshot (mspp-view-NNN.png)
  SPACE  play / pause the time series
  LEFT/RIGHT  previous / next frame
  TAB    show / hide the panel
  H, F1  this help
  Q, ESC quit"""

RENDER = ("method", "slices", "slices_per_pass", "shadows", "background", "transparent")
ILLUMINATION = ("translucency", "shading", "light_color", "shadow_tint", "ambient")
SHOWN = RENDER + ILLUMINATION
"""The declared settings the panel shows, in order (their ``set`` names): :data:`RENDER` in
the render section, :data:`ILLUMINATION` in the illumination section."""

WIDGETS = {
    "choice": "combo",
    "bool": "checkbox",
    "colour": "color_edit3",
    "int": "slider_int",
    "float": "slider_float",
    "vec3": "drag_float3",
    "box": "drag_float_range2",  # one per axis
    "planes": "drag_float4",  # one per plane
}
"""The imgui widget that shows a setting of each kind (a float without a range: drag_float)."""

TF_NAMES = [*PRESETS, *(n for n in BUILTIN if n != "grey")]  # presets, colour maps
WINDOW_NAMES = ["auto", "full", *WINDOW_PRESETS]
CUSTOM = "(custom)"
"""What a preset box shows when the value is none of its presets (edited, or from a file)."""

OVERLAY_LABELS = {
    "colorbar": "colour bar (value window)",
    "scale": "scale bar",
    "axes": "orientation marker",
}
"""The overlays' checkboxes (:data:`mspp.overlays.OVERLAYS`)."""

OTHER_LABELS = (
    "window",
    "window preset",
    "preset",
    "frame",
    "colour point",
    "position",
    "colour",
    "file",
    "crop x",
    "clip planes 1",
    "render ms",
)
"""Labels of widgets besides the declared settings', for the width of the label column."""

FLAGS = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_saved_settings


class Panel:
    """Draws the panel each frame for a :class:`.app.ViewerApp`."""

    def __init__(self, app) -> None:
        self.app = app
        self.tf_editor = TFEditor()
        self.error = ""
        self._crop_box_shown = False
        self._collapsed = False  # as imgui last had it
        self._size: tuple[int, int] | None = None  # imgui's window size, while open
        self.resizing = False  # the user drags the panel's edge: the view renders as a preview
        self._presets: dict[str, TransferFunction] = {}
        self._windows: tuple[object, dict[str, tuple[float, float]]] | None = None

    def _set(self, name: str, value) -> None:
        try:
            set_value(self.app.state, name, value)
            self.error = ""
        except MsppError as exc:
            self.error = str(exc)

    # -- docking -----------------------------------------------------------------------------

    def _dock(self) -> None:
        """Place the panel where the layout has it: at the right edge, the window's height;
        its width is the user's to drag within :data:`PANEL_MIN`..:data:`PANEL_MAX` unless
        the layout changed it (a script, the window's height, collapsing)."""
        s = self.app.state
        x, y, w, h = self.app.layout.panel
        imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
        if s.panel_collapsed != self._collapsed:  # set from outside (a script): tell imgui
            imgui.set_next_window_collapsed(s.panel_collapsed, imgui.Cond_.always)
        if s.panel_collapsed or self._size != (w, h):
            imgui.set_next_window_size(imgui.ImVec2(w, h), imgui.Cond_.always)
        else:
            lo, hi = min(PANEL_MIN, w), max(min(PANEL_MAX, x + w - 1), w)
            imgui.set_next_window_size_constraints(imgui.ImVec2(lo, h), imgui.ImVec2(hi, h))

    def _track(self) -> None:
        """Take back what the user did to the panel: its arrow (collapsed), its left edge
        (width); the layout follows on the next frame."""
        s = self.app.state
        collapsed = imgui.is_window_collapsed()
        if collapsed != self._collapsed:
            s.panel_collapsed = self._collapsed = collapsed
        if collapsed:
            self._size, self.resizing = None, False
            return
        size = (int(imgui.get_window_width()), int(imgui.get_window_height()))
        if self._size is not None and size != self._size:
            s.panel_width = size[0]
            self.resizing = imgui.is_mouse_down(0)
        elif not imgui.is_mouse_down(0):
            self.resizing = False
        self._size = size

    # -- the panel ---------------------------------------------------------------------------

    def draw(self) -> None:
        """The panel (unless hidden) and the help overlay (when asked for)."""
        s = self.app.state
        if s.show_help:
            self._help()
        if not s.show_panel or self.app.layout.panel is None:
            return
        self._dock()
        expanded, _ = imgui.begin("mspp", None, FLAGS)
        self._track()
        if expanded:
            imgui.push_item_width(-self._label_width())
            self._contents()
            imgui.pop_item_width()
        imgui.end()

    def _label_width(self) -> float:
        """The label column: the longest label and the gap before it."""
        labels = [DECLARED[name][1].ui_label for name in SHOWN] + list(OTHER_LABELS)
        widest = max(imgui.calc_text_size(label).x for label in labels)
        return widest + imgui.get_style().item_inner_spacing.x + 4

    def _contents(self) -> None:
        s = self.app.state
        self._rates()
        if len(s.frames) > 1:
            self._series()
        if imgui.collapsing_header("render", imgui.TreeNodeFlags_.default_open):
            self._settings(RENDER)
        if imgui.collapsing_header("illumination"):
            self._settings(ILLUMINATION)
        if imgui.collapsing_header("transfer function", imgui.TreeNodeFlags_.default_open):
            self._transfer_function()
        if s.show_crop_box and not self._crop_box_shown:  # B opens the section
            imgui.set_next_item_open(True)
        self._crop_box_shown = s.show_crop_box
        if imgui.collapsing_header("clipping"):
            self._clipping()
        if imgui.collapsing_header("overlays"):
            self._overlays()
        if imgui.collapsing_header("statistics", imgui.TreeNodeFlags_.default_open):
            self._statistics()
        if imgui.button("screenshot (S)"):
            app = self.app
            app.request_screenshot(app.next_screenshot_path(), "volume", app.screenshot_size)
        imgui.same_line()
        if imgui.button("reset view (R)"):
            s.reset_view()
        imgui.same_line()
        if imgui.button("help (H)"):
            s.show_help = not s.show_help
        if self.error:
            imgui.push_style_color(imgui.Col_.text, imgui.ImVec4(1, 0.4, 0.4, 1))
            imgui.text_wrapped(self.error)
            imgui.pop_style_color()
        elif self.app.message:
            imgui.text_wrapped(self.app.message)

    def _rates(self) -> None:
        """FPS and milliseconds of the frames rendered, still and while dragging (frames that
        only redraw the panel do not count)."""
        rates = self.app.rates()
        parts = []
        for kind, name in (("still", "still"), ("interaction", "drag")):
            r = rates[kind]
            parts.append(f"{name} {r[0]:.1f} FPS, {r[1]:.0f} ms" if r else f"{name} -")
        imgui.text_wrapped("   ".join(parts))

    def _settings(self, names=SHOWN) -> None:
        """The widgets of the declared settings ``names`` (default :data:`SHOWN`)."""
        for name in names:
            self._setting(name)

    def _setting(self, name: str) -> None:
        """The widget of the declared setting ``name``; a change goes to :func:`set_value`."""
        spec = DECLARED[name][1]
        method = METHODS[self.app.state.settings.method]
        unused = name == "slices_per_pass" and not method.multi_slice
        if unused:  # one slice per pass: nothing to choose
            imgui.begin_disabled(True)
        try:
            self._setting_widget(name, spec)
        finally:
            if unused:
                imgui.end_disabled()

    def _setting_widget(self, name: str, spec: Setting) -> None:
        value = get_value(self.app.state, name)
        bounds = self._range(name, spec)
        if spec.auto:  # a checkbox for "auto", the slider when a number is set
            changed, auto = imgui.checkbox(f"auto {spec.ui_label}", value == AUTO)
            if changed:
                self._set(name, AUTO if auto else self._in_use(name, bounds))
                return
            if value == AUTO:
                return
        changed, value = _widget(spec, value, bounds)
        if not changed:
            return
        if name == "method":  # keep n in the new method's range
            hi = self._max_slices_per_pass(value)
            n = self.app.state.settings.slices_per_pass
            if n != AUTO and n > hi:
                self._set("slices_per_pass", hi)
        self._set(name, value)

    def _in_use(self, name: str, bounds: tuple[float, float] | None) -> int:
        """What the last frame used for the ``auto`` setting ``name`` (the slider starts there
        when auto is switched off), within ``bounds``."""
        st = self.app.renderer.stats
        value = getattr(st, name, None) if st is not None else None
        if bounds is None:
            return int(value or 1)
        lo, hi = (int(x) for x in bounds)
        return min(max(int(value or lo), lo), hi)

    def _clipping(self) -> None:
        """The crop (a range per axis), the crop box widget's switch, the clip planes (each
        ``n, d`` with a remove button) and a button adding a plane that cuts the front half
        away (its normal along the view: it keeps what is behind the box centre)."""
        s = self.app.state
        self._setting("crop")
        changed, v = imgui.checkbox("crop box widget (B)", s.show_crop_box)
        if changed:
            self._set("crop_box", v)
        imgui.same_line()
        if imgui.button("reset crop"):
            self._set("crop", FULL_BOX)
        self._setting("clip")
        planes = get_value(s, "clip")
        if len(planes) < MAX_CLIP_PLANES and imgui.button("add plane (cuts the front away)"):
            n = s.camera.view_direction()
            self._set("clip", (*planes, (*(float(x) for x in n), 0.0)))
        imgui.text_disabled("kept: n . p + d >= 0 (box centre 0, largest side 1)")

    def _overlays(self) -> None:
        """A checkbox for each overlay drawn over the view (:mod:`mspp.overlays`)."""
        s = self.app.state
        for name, label in OVERLAY_LABELS.items():
            changed, on = imgui.checkbox(label, name in s.overlays)
            if changed:
                rest = [n for n in s.overlays if n != name]
                self._set("overlays", [*rest, name] if on else rest)

    def _max_slices_per_pass(self, method: str) -> int:
        st = self.app.state.settings
        return METHODS[method].max_slices_per_pass(self.app.renderer.max_targets, st.shadows)

    def _range(self, name: str, spec: Setting) -> tuple[float, float] | None:
        if name == "slices_per_pass":  # what the method takes on this GPU
            return 1, self._max_slices_per_pass(self.app.state.settings.method)
        return spec.ui_range()

    def _transfer_function(self) -> None:
        s = self.app.state
        lo, hi = s.window
        vlo, vhi = s.frames[0].value_range
        span = max(vhi - vlo, 1e-6)
        changed, (a, b) = imgui.drag_float2("window", [lo, hi], span / 500, vlo, vhi)
        if changed and b > a:
            self._set("window", (a, b))
        self._preset_box("window preset", WINDOW_NAMES, self.window_preset(), "window")
        self._preset_box("preset", TF_NAMES, self.tf_preset(), "tf")
        tf, msg = self.tf_editor.draw(s.tf, s.volume)
        if tf != s.tf:
            self._set("tf", tf)
        if msg:
            self.app.message = msg

    def _preset_box(self, label: str, names: list[str], current: str | None, name: str) -> None:
        """A combo of ``names`` showing ``current`` (:data:`CUSTOM` when it is None); the
        preset picked is set as ``name``."""
        shown = names.index(current) if current in names else len(names)
        changed, i = imgui.combo(label, shown, [*names, CUSTOM])
        if changed and i < len(names):
            self._set(name, names[i])

    def tf_preset(self) -> str | None:
        """The preset (or colour map) the transfer function is, unedited; else None."""
        tf = self.app.state.tf
        if tf.name not in TF_NAMES:
            return None
        preset = self._presets.get(tf.name)
        if preset is None:
            preset = self._presets[tf.name] = TransferFunction.preset(tf.name)
        return tf.name if tf == preset else None

    def window_preset(self) -> str | None:
        """The first of :data:`WINDOW_NAMES` that gives the current value window; else
        None (a window dragged or typed)."""
        s = self.app.state
        volume = s.frames[0]
        if self._windows is None or self._windows[0] is not volume.data:
            with warnings.catch_warnings():  # a CT preset on other data: asked, not chosen
                warnings.simplefilter("ignore", MsppWarning)
                windows = {name: resolve_window(name, volume) for name in WINDOW_NAMES}
            self._windows = (volume.data, windows)
        window = tuple(float(x) for x in s.window)
        for name, w in self._windows[1].items():
            if np.allclose(window, w, rtol=1e-6, atol=0):
                return name
        return None

    def _series(self) -> None:
        s = self.app.state
        changed, v = imgui.checkbox("play (SPACE)", s.playing)
        if changed:
            self._set("playing", v)
        changed, v = imgui.slider_int("frame", s.frame, 0, len(s.frames) - 1)
        if changed:
            self._set("frame", v)
        changed, v = imgui.slider_float("steps/s", s.play_rate, 0.5, 60.0, "%.1f")
        if changed:
            self._set("play_rate", v)
        pb = self.app.playback
        rate = pb.steps_per_second()
        if s.playing and rate is not None:
            imgui.text(
                f"playing {rate:.1f} steps/s" + (", interaction quality" if pb.behind else "")
            )
        imgui.text(s.volume.name)

    def _statistics(self) -> None:
        app = self.app
        st = app.renderer.stats
        ms = np.asarray(app.history_ms, dtype=np.float32)
        if len(ms):
            imgui.plot_lines(
                "render ms",
                ms,
                overlay_text=f"last {ms[-1]:.0f} ms",
                scale_min=0.0,
                graph_size=imgui.ImVec2(0, 50),
            )
        renders = app.renders
        imgui.text(f"rendered: {renders['still']} still, {renders['interaction']} while dragging")
        if st is not None:
            gpu = "n/a" if not np.isfinite(st.gpu_ms) else f"{st.gpu_ms:.1f} ms"
            imgui.text(f"{st.method}, {st.slices} slices, n = {st.slices_per_pass}")
            imgui.text(f"passes {st.passes}  draw calls {st.draw_calls}  GPU {gpu}")
            imgui.text(f"view {st.size[0]}x{st.size[1]}{'  (preview)' if app.preview else ''}")
        if app.screenshot_size is not None:
            w, h = app.screenshot_size
            imgui.text(f"screenshots {w}x{h}")

    def _help(self) -> None:
        io = imgui.get_io()
        imgui.set_next_window_pos(
            imgui.ImVec2(io.display_size.x * 0.5, io.display_size.y * 0.5),
            imgui.Cond_.always,
            imgui.ImVec2(0.5, 0.5),
        )
        imgui.set_next_window_bg_alpha(0.9)
        flags = imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.always_auto_resize
        imgui.begin("help", None, flags)
        imgui.text(HELP)
        imgui.end()


def _widget(spec: Setting, value, bounds: tuple[float, float] | None) -> tuple[bool, object]:
    """Draw the :data:`WIDGETS` widget of ``spec`` showing ``value``: ``(changed, value)``."""
    label, kind = spec.ui_label, spec.kind
    if kind == "choice":
        items = list(spec.choice_list())
        changed, i = imgui.combo(label, items.index(value), items)
        return changed, items[i]
    if kind == "bool":
        return imgui.checkbox(label, value)
    if kind in ("colour", "vec3"):
        changed, v = getattr(imgui, WIDGETS[kind])(label, list(value))
        return changed, tuple(v)
    if kind == "box":
        return _box_widget(label, value)
    if kind == "planes":
        return _planes_widget(label, value)
    if bounds is None:
        return imgui.drag_float(label, value)
    return getattr(imgui, WIDGETS[kind])(label, value, *bounds)


def _box_widget(label: str, value) -> tuple[bool, tuple[float, ...]]:
    """A crop: a range of fractions per axis (``crop x`` ...), kept at least ``MIN_SIZE``
    wide."""
    out, any_changed = list(value), False
    for i, axis in enumerate("xyz"):
        lo, hi = out[2 * i], out[2 * i + 1]
        changed, a, b = imgui.drag_float_range2(f"{label} {axis}", lo, hi, 0.002, 0.0, 1.0)
        if changed:
            a, b = min(max(a, 0.0), 1.0 - MIN_SIZE), min(max(b, 0.0), 1.0)
            if b - a < MIN_SIZE:  # the end that moved stops short of the other
                a, b = (b - MIN_SIZE, b) if a != lo else (a, a + MIN_SIZE)
            out[2 * i], out[2 * i + 1] = a, b
            any_changed = True
    return any_changed, tuple(out)


def _planes_widget(label: str, value) -> tuple[bool, tuple[tuple[float, ...], ...]]:
    """Clip planes: ``nx, ny, nz, d`` of each (``clip planes 1`` ...) with a button removing
    it."""
    planes, any_changed = [tuple(p) for p in value], False
    for i, p in enumerate(list(planes)):
        changed, v = imgui.drag_float4(f"{label} {i + 1}", list(p), 0.005, -2.0, 2.0)
        if changed:
            planes[i], any_changed = tuple(v), True
        imgui.same_line()
        if imgui.small_button(f"x##{label}{i}"):
            planes[i], any_changed = None, True
    return any_changed, tuple(p for p in planes if p is not None)
