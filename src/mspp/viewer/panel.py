"""The imgui panel of ``mspp view``: render settings, illumination, value window, transfer
function, time series, statistics and the frame-time graph; and the keyboard help overlay.

Every change goes through :func:`.state.set_value` (or the transfer-function editor's edit
functions), as the script's ``set`` events do; a refused value shows its message in the panel.
The render and illumination settings it shows (:data:`SHOWN`) are drawn from their
declarations (:mod:`mspp.settings`): the widget from the setting's kind (:data:`WIDGETS`), the
label and a slider's range from the declaration, the slices per pass up to what the method
takes on this GPU.
"""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from ..errors import MsppError
from ..methods import METHODS
from ..colormaps import BUILTIN
from ..scene import FULL_BOX, MAX_CLIP_PLANES, PRESETS
from ..windows import WINDOW_PRESETS
from ..settings import AUTO, Setting
from .cropbox import MIN_SIZE
from .state import DECLARED, get_value, set_value
from .tfeditor import TFEditor

HELP = """mouse
  left drag          orbit
  right/middle drag  pan
  wheel              zoom
  shift + left drag  move the light
  left drag a handle move a face of the crop box (B)
keys
  R      reset view
  B      show / hide the crop box widget
  S, P   screenshot (mspp-view-NNN.png)
  SPACE  play / pause the time series
  LEFT/RIGHT  previous / next frame
  TAB    show / hide the panel
  H, F1  this help
  Q, ESC quit"""

SHOWN = (
    "method",
    "slices",
    "slices_per_pass",
    "shadows",
    "background",
    "translucency",
    "shading",
    "light_color",
    "shadow_tint",
    "ambient",
)
"""The declared settings the panel shows, in order (their ``set`` names)."""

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


class Panel:
    """Draws the panel each frame for a :class:`.app.ViewerApp`."""

    def __init__(self, app) -> None:
        self.app = app
        self.tf_editor = TFEditor()
        self.error = ""
        self._crop_box_shown = False

    def _set(self, name: str, value) -> None:
        try:
            set_value(self.app.state, name, value)
            self.error = ""
        except MsppError as exc:
            self.error = str(exc)

    def draw(self) -> None:
        """The panel (unless hidden) and the help overlay (when asked for)."""
        s = self.app.state
        if s.show_help:
            self._help()
        if not s.show_panel:
            return
        imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size(imgui.ImVec2(330, 0), imgui.Cond_.first_use_ever)
        imgui.set_next_window_bg_alpha(0.85)
        imgui.begin("mspp")
        self._settings()
        if s.show_crop_box and not self._crop_box_shown:  # B opens the section
            imgui.set_next_item_open(True)
        self._crop_box_shown = s.show_crop_box
        if imgui.collapsing_header("clipping"):
            self._clipping()
        if imgui.collapsing_header("transfer function", imgui.TreeNodeFlags_.default_open):
            self._transfer_function()
        if len(s.frames) > 1 and imgui.collapsing_header(
            "time series", imgui.TreeNodeFlags_.default_open
        ):
            self._series()
        if imgui.collapsing_header("statistics", imgui.TreeNodeFlags_.default_open):
            self._statistics()
        if imgui.button("screenshot (S)"):
            self.app.request_screenshot(self.app.next_screenshot_path(), "volume")
        imgui.same_line()
        if imgui.button("reset view (R)"):
            s.reset_view()
        imgui.same_line()
        if imgui.button("help (H)"):
            s.show_help = not s.show_help
        if self.error:
            imgui.text_colored(imgui.ImVec4(1, 0.4, 0.4, 1), self.error)
        elif self.app.message:
            imgui.text_disabled(self.app.message)
        imgui.end()

    def _settings(self) -> None:
        """The :data:`SHOWN` settings' widgets."""
        for name in SHOWN:
            self._setting(name)

    def _setting(self, name: str) -> None:
        """The widget of the declared setting ``name``; a change goes to :func:`set_value`."""
        spec = DECLARED[name][1]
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
        changed, i = imgui.combo("window preset", 0, ["(choose)", *WINDOW_NAMES])
        if changed and i > 0:
            self._set("window", WINDOW_NAMES[i - 1])
        names = ["(choose)", *TF_NAMES]
        changed, i = imgui.combo("preset", 0, names)
        if changed and i > 0:
            self._set("tf", TF_NAMES[i - 1])
        tf, msg = self.tf_editor.draw(s.tf, s.volume)
        if tf != s.tf:
            self._set("tf", tf)
        if msg:
            self.app.message = msg

    def _series(self) -> None:
        s = self.app.state
        changed, v = imgui.checkbox("play (SPACE)", s.playing)
        if changed:
            self._set("playing", v)
        changed, v = imgui.slider_int("frame", s.frame, 0, len(s.frames) - 1)
        if changed:
            self._set("frame", v)
        imgui.text(s.volume.name)

    def _statistics(self) -> None:
        app = self.app
        st = app.renderer.stats
        ms = np.asarray(app.frame_ms, dtype=np.float32)
        if len(ms):
            fps = 1000.0 / max(float(np.mean(ms[-30:])), 1e-3)
            imgui.plot_lines(
                "frame ms",
                ms,
                overlay_text=f"{ms[-1]:.1f} ms  {fps:.1f} FPS",
                scale_min=0.0,
                graph_size=imgui.ImVec2(0, 50),
            )
        if st is not None:
            gpu = "n/a" if not np.isfinite(st.gpu_ms) else f"{st.gpu_ms:.1f} ms"
            imgui.text(f"{st.method}, {st.slices} slices, n = {st.slices_per_pass}")
            imgui.text(f"passes {st.passes}  draw calls {st.draw_calls}  GPU {gpu}")
            imgui.text(f"{st.size[0]}x{st.size[1]}{'  (preview)' if app.preview else ''}")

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
