"""Settings declared once (:mod:`mspp.settings`): the scene dataclasses validate from their
declarations, and the command-line options, the viewer's ``set`` names, the panel and the
notebook controls are derived from the same declarations."""

from __future__ import annotations

import math
import re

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
