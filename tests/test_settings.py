"""Settings declared once (:mod:`mspp.settings`): the scene dataclasses validate from their
declarations, and the command-line options, the viewer's ``set`` names, the panel and the
notebook controls are derived from the same declarations."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mspp import Camera, DirectionalLight, Illumination, InputError, PointLight, RenderSettings
from mspp.settings import Setting, describe, specs


def _ids(cases) -> list[str]:
    return [f"{cls.__name__}.{name}" for cls, name, _ in cases]


CLASSES = (RenderSettings, Illumination, Camera, DirectionalLight, PointLight)
ALL = [(cls, name, spec) for cls in CLASSES for name, spec in specs(cls).items()]
BOUNDED = [x for x in ALL if x[2].kind in ("int", "float") and x[2].lo is not None]
CHOICES = [x for x in ALL if x[2].kind == "choice"]
NUMBERS = [x for x in ALL if x[2].kind in ("int", "float")]
VECTORS = [x for x in ALL if x[2].kind in ("colour", "vec3")]


def _outside(spec: Setting) -> list[float]:
    """Values just beyond each end of the spec's range."""
    step = 1 if spec.kind == "int" else 1e-3
    return [spec.lo - step, spec.hi + step]


@pytest.mark.parametrize("cls,name,spec", ALL, ids=_ids(ALL))
def test_the_declared_default_is_the_field_default(cls, name, spec):
    assert getattr(cls(), name) == spec.default
    assert spec.name == name


@pytest.mark.parametrize("cls,name,spec", BOUNDED, ids=_ids(BOUNDED))
def test_a_value_out_of_range_is_refused_naming_the_range(cls, name, spec):
    for v in _outside(spec):
        with pytest.raises(InputError, match=re.escape(spec.range_text())) as exc:
            cls(**{name: v})
        assert spec.title in str(exc.value)
    for v in (spec.lo, spec.hi):  # the ends are in range
        assert getattr(cls(**{name: v}), name) == v


@pytest.mark.parametrize("cls,name,spec", NUMBERS, ids=_ids(NUMBERS))
def test_numbers_are_finite_and_of_their_type(cls, name, spec):
    for bad in (math.nan, math.inf, "1", True):
        with pytest.raises(InputError, match=spec.title):
            cls(**{name: bad})


@pytest.mark.parametrize("cls,name,spec", CHOICES, ids=_ids(CHOICES))
def test_an_unknown_choice_is_refused_listing_the_choices(cls, name, spec):
    with pytest.raises(InputError, match=f"unknown {spec.title}") as exc:
        cls(**{name: "nope"})
    assert ", ".join(spec.choice_list()) in str(exc.value)
    for choice in spec.choice_list():
        assert getattr(cls(**{name: choice}), name) == choice


def test_method_choices_are_the_registry():
    from mspp.methods import METHODS

    assert specs(RenderSettings)["method"].choice_list() == tuple(METHODS)


@pytest.mark.parametrize("cls,name,spec", VECTORS, ids=_ids(VECTORS))
def test_colours_and_vectors_are_three_finite_numbers(cls, name, spec):
    for bad in ((1, 1), (0, math.nan, 0), "red"):
        with pytest.raises(InputError, match=spec.title):
            cls(**{name: bad})
    if spec.kind == "colour":
        with pytest.raises(InputError, match=re.escape("[0, 1]")):
            cls(**{name: (0.5, 1.5, 0)})


def test_settings_convert_to_their_type():
    import numpy as np

    s = RenderSettings(slices=np.int64(64), early_termination=1, background=[0, 0.5, 1])
    assert type(s.slices) is int and type(s.early_termination) is float
    assert s.background == (0.0, 0.5, 1.0)
    assert Illumination(translucency=np.float32(0.5)).translucency == 0.5
    with pytest.raises(InputError, match="must not be zero"):
        DirectionalLight(direction=(0, 0, 0))
    with pytest.raises(InputError, match="camera distance must be positive"):
        Camera(distance=0)
    assert Camera(distance=None).distance is None


def test_every_setting_but_the_camera_target_has_a_flag():
    assert {(cls.__name__, name) for cls, name, s in ALL if s.flag is None} == {
        ("Camera", "target")
    }


def test_what_both_lights_have_is_declared_once():
    for name in ("color", "ambient", "space"):
        assert specs(DirectionalLight)[name] == specs(PointLight)[name]


def test_help_fills_in_the_declared_default_and_range():
    spec = specs(RenderSettings)["early_termination"]
    assert f"(default {describe(spec.default)})" in spec.help_text()
    assert "0.5..1" in spec.help_text()
    assert describe((1.0, -1.0, -1.0)) == "1,-1,-1" and describe(0.0) == "0"


def test_a_setting_needs_a_kind_it_can_tell():
    with pytest.raises(TypeError, match="kind"):
        Setting(None)
    with pytest.raises(TypeError, match="kind"):
        Setting(1, kind="matrix")


# -- the command-line options --------------------------------------------------------------------

FLAGGED = [x for x in ALL if x[2].flag is not None]
# options whose default the command fills in itself: --up (the demo's -z), --light-pos (a
# directional light when absent), --max-memory (no budget while reading)
UNSET = {"up", "position", "max_volume_mib"}


def _render_args(*argv: str):
    from mspp.cli import build_parser

    return build_parser().parse_args(["render", "in.nrrd", "-o", "out.png", *argv])


def _actions() -> dict:
    from mspp.cli import build_parser

    render = build_parser()._subparsers._group_actions[0].choices["render"]
    return {flag: a for a in render._actions for flag in a.option_strings}


@pytest.mark.parametrize("cls,name,spec", FLAGGED, ids=_ids(FLAGGED))
def test_every_flag_is_an_option_made_from_its_declaration(cls, name, spec):
    action = _actions()[spec.flag]
    assert action.dest == spec.dest and action.help == spec.help_text()
    if spec.is_switch:
        assert action.nargs == 0 and action.default is False
        return
    assert action.default == (None if name in UNSET else spec.default)
    assert action.metavar == spec.metavar
    if spec.kind == "choice":
        assert tuple(action.choices) == spec.choice_list()


@pytest.mark.parametrize("cls,name,spec", BOUNDED, ids=_ids(BOUNDED))
def test_argparse_refuses_as_the_dataclass_does(cls, name, spec, capsys):
    for v in _outside(spec):
        with pytest.raises(InputError) as refused:
            cls(**{name: v})
        with pytest.raises(SystemExit) as exc:
            _render_args(spec.flag, str(v))
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("mspp: error:")
        # the same sentence, naming the flag instead of the field
        assert str(refused.value).replace(spec.title, spec.flag, 1) in err


def test_settings_from_args_are_the_declared_defaults_and_the_switches():
    from mspp.options import settings_from_args

    for cls in CLASSES:
        assert cls(**settings_from_args(cls, _render_args())) == cls()
    args = _render_args("--no-shadows", "--no-empty-skip", "--orthographic", "--slices", "64")
    s = RenderSettings(**settings_from_args(RenderSettings, args))
    assert (s.shadows, s.skip_empty, s.slices) == (False, False, 64)
    assert Camera(**settings_from_args(Camera, args)).projection == "orthographic"


def test_method_choices_come_from_the_registry():
    from mspp.cli import build_parser
    from mspp.methods import METHODS

    compare = build_parser()._subparsers._group_actions[0].choices["compare"]
    actions = {flag: a for a in compare._actions for flag in a.option_strings}
    assert actions["--method"].choices == list(METHODS)
    assert actions["--compare-method"].choices == [n for n, m in METHODS.items() if m.comparable]


# -- the viewer: set names, panel, notebook ----------------------------------------------------


def _state(**kw):
    import numpy as np

    from mspp import TransferFunction, Volume
    from mspp.viewer.state import ViewerState

    return ViewerState(
        frames=[Volume(np.zeros((4, 4, 4), np.float32))],
        tf=TransferFunction.preset("grayscale"),
        camera=Camera(),
        light=DirectionalLight(),
        illumination=Illumination(),
        settings=RenderSettings(),
        **kw,
    )


def test_every_declared_setting_has_a_set_name():
    from mspp.viewer.state import DECLARED, SCENE_OBJECTS, SETTERS

    for attr, classes in SCENE_OBJECTS.items():
        for cls in classes:
            for spec in specs(cls).values():
                assert DECLARED[spec.set_key] == (attr, spec) and spec.set_key in SETTERS
    assert {cls for classes in SCENE_OBJECTS.values() for cls in classes} == set(CLASSES)
    # the names scripts used before the declarations
    old = "method slices slices_per_pass shadows background translucency shading shadow_tint"
    old += " light_color light_direction ambient azimuth elevation window tf frame playing"
    assert set(old.split()) <= set(SETTERS)


STATE_BOUNDED = [x for x in BOUNDED if x[0] is not PointLight]


@pytest.mark.parametrize("cls,name,spec", STATE_BOUNDED, ids=_ids(STATE_BOUNDED))
def test_set_value_refuses_as_the_dataclass_does(cls, name, spec):
    from mspp.viewer.state import get_value, set_value

    st = _state()
    for v in _outside(spec):
        with pytest.raises(InputError, match=re.escape(spec.range_text())):
            set_value(st, spec.set_key, v)
    set_value(st, spec.set_key, spec.hi)
    assert get_value(st, spec.set_key) == spec.hi


def test_set_value_checks_slices_per_pass_against_the_gpu_once_known():
    from mspp.viewer.state import set_value

    st = _state()
    set_value(st, "slices_per_pass", 12)  # unknown GPU: only the declaration's 1..64
    st = _state(max_targets=6)
    set_value(st, "slices_per_pass", 12)  # the default method, mspp-fused, takes up to 64
    set_value(st, "slices_per_pass", "auto")  # each method's own n, within the GPU's
    set_value(st, "method", "mspp")  # MSPP's light pass: one colour attachment per slice
    with pytest.raises(InputError, match=r"1\.\.6 slices per pass on this GPU"):
        set_value(st, "slices_per_pass", 7)
    set_value(st, "shadows", False)
    set_value(st, "slices_per_pass", 7)  # unshadowed MSPP is not bound by the attachments
    with pytest.raises(InputError, match="bad value for background"):
        set_value(st, "background", "red")


class _FakeImgui:
    """Records the widgets the panel draws and answers as if the user set ``edits``."""

    def __init__(self, edits: dict):
        self.drawn: list[tuple] = []
        self.edits = edits
        self.disabled: list[str] = []  # the labels drawn disabled
        self._off = False

    def begin_disabled(self, disabled: bool = True) -> None:
        self._off = disabled

    def end_disabled(self) -> None:
        self._off = False

    def __getattr__(self, widget: str):
        def draw(label, value, *rest):
            self.drawn.append((widget, label, rest))
            if self._off:
                self.disabled.append(label)
            return (True, self.edits[label]) if label in self.edits else (False, value)

        return draw


def test_the_panel_draws_each_shown_setting_with_the_widget_of_its_kind(monkeypatch):
    pytest.importorskip("imgui_bundle", reason="the viewer extra: pip install 'mspp[viewer]'")
    from types import SimpleNamespace

    from mspp.viewer import panel
    from mspp.viewer.state import DECLARED, set_value

    st = _state(max_targets=6)
    set_value(st, "method", "mspp")
    set_value(st, "slices", 256)
    set_value(st, "slices_per_pass", 4)
    fake = _FakeImgui({"slices": 100, "translucency": 0.5, "shading": 1})
    monkeypatch.setattr(panel, "imgui", fake)
    stats = SimpleNamespace(slices=123, slices_per_pass=16, light_size=512)
    renderer = SimpleNamespace(max_targets=6, stats=stats)
    p = panel.Panel(SimpleNamespace(state=st, renderer=renderer))
    p._settings()
    shown = [DECLARED[name][1] for name in panel.SHOWN]
    widgets = []
    for spec in shown:  # an "auto" setting: its checkbox, then (set to a number) its slider
        if spec.auto:
            widgets.append(("checkbox", f"auto {spec.ui_label}"))
        widgets.append((panel.WIDGETS[spec.kind], spec.ui_label))
    assert [(w, label) for w, label, _ in fake.drawn] == widgets
    ranges = {label: rest for _, label, rest in fake.drawn}
    assert fake.disabled == []  # mspp takes several slices per pass
    assert ranges["slices"] == specs(RenderSettings)["slices"].ui == (16, 1024)
    assert ranges["slices per pass"] == (1, 6)  # mspp with shadows: the GPU's attachments
    assert ranges["translucency"] == (0.0, 1.0)
    assert ranges["method"][0] == list(specs(RenderSettings)["method"].choice_list())
    il = st.illumination
    assert (st.settings.slices, il.translucency, il.shading) == (100, 0.5, "phong")
    # a method that takes fewer slices per pass brings n into its range
    fake.drawn.clear()
    fake.edits = {"method": ranges["method"][0].index("half-angle")}
    p._settings()
    assert (st.settings.method, st.settings.slices_per_pass) == ("half-angle", 1)
    assert {label: rest for _, label, rest in fake.drawn}["slices per pass"] == (1, 1)
    # half-angle draws one slice per pass: the control (drawn after the method) is disabled
    assert fake.disabled == ["auto slices per pass", "slices per pass"]
    # the defaults are "auto": a checkbox only; switched off, the slider starts at what the
    # last frame used
    st = _state(max_targets=6)
    p = panel.Panel(SimpleNamespace(state=st, renderer=renderer))
    fake.drawn.clear()
    fake.edits = {"auto slices": False}
    p._settings()
    labels = [label for _, label, _ in fake.drawn]
    assert "auto slices" in labels and "slices" not in labels and "slices per pass" not in labels
    assert st.settings.slices == 123 and st.settings.slices_per_pass == "auto"


def test_notebook_controls_are_made_from_the_declarations():
    pytest.importorskip("ipywidgets", reason="the notebook extra: pip install 'mspp[notebook]'")
    import ipywidgets as w

    from mspp.viewer.notebook import CONTROLS, control
    from mspp.viewer.state import DECLARED

    kinds = {"choice": w.Dropdown, "bool": w.Checkbox, "float": w.FloatSlider}
    for name in CONTROLS:
        spec = DECLARED[name][1]
        widget, convert = control(spec, spec.default)
        assert isinstance(widget, kinds[spec.kind]) and widget.description == spec.ui_label
        assert convert(widget.value) == spec.default
    slices, _ = control(specs(RenderSettings)["slices"], 256)
    assert isinstance(slices, w.IntSlider) and (slices.min, slices.max) == (16, 1024)
    tint, convert = control(specs(Illumination)["shadow_tint"], (1.0, 0.6, 0.2))
    assert isinstance(tint, w.ColorPicker) and tint.value == "#ff9933"
    assert convert(tint.value) == (1.0, 0.6, 0.2)


def test_the_panel_clipping_section_edits_crop_and_planes(monkeypatch):
    pytest.importorskip("imgui_bundle", reason="the viewer extra: pip install 'mspp[viewer]'")
    from types import SimpleNamespace

    from mspp.viewer import panel

    class Fake:
        """Answers as a user would: drags crop y to 0.2..0.8, presses the add-plane button."""

        def __init__(self):
            self.drawn = []

        def drag_float_range2(self, label, lo, hi, *rest):
            self.drawn.append(label)
            return label == "crop y", 0.2, 0.8

        def drag_float4(self, label, v, *rest):
            self.drawn.append(label)
            return False, v

        def button(self, label):
            return label.startswith("add plane")

        def checkbox(self, label, value):
            return False, value

        def __getattr__(self, name):  # same_line, small_button, text_disabled
            return lambda *a, **k: False

    st = _state(max_targets=6)
    fake = Fake()
    monkeypatch.setattr(panel, "imgui", fake)
    p = panel.Panel(SimpleNamespace(state=st, renderer=SimpleNamespace(max_targets=6)))
    p._clipping()
    assert fake.drawn == ["crop x", "crop y", "crop z"]  # no planes yet
    assert st.settings.crop == (0.0, 1.0, 0.2, 0.8, 0.0, 1.0)
    (plane,) = st.settings.clip_planes  # added: through the centre, cutting the front away
    assert plane[3] == 0 and np.allclose(plane[:3], st.camera.view_direction())
    p._clipping()
    assert fake.drawn[3:] == ["crop x", "crop y", "crop z", "clip planes 1"]
    assert not p.error
