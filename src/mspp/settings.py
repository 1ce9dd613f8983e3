"""Settings declared once, on the dataclass field they belong to.

A field of the scene dataclasses (:mod:`mspp.scene`) that a user sets carries a :class:`Setting`
in its ``dataclasses.field`` metadata: its kind, range or choices, default, the name in messages,
its command-line flag and help, and what a UI needs (a narrower slider range, the viewer's name
for it)::

    slices: int = setting(256, lo=1, hi=8192, flag="--slices", metavar="N",
                          help="number of slices (default {default})", ui=(16, 1024))

Everything else is derived from these declarations: the dataclasses' validation
(:func:`validate`, called by their ``__post_init__``), the argparse options of
:mod:`mspp.options`, the viewer's ``set`` names (:mod:`mspp.viewer.state`), the imgui panel
(:mod:`mspp.viewer.panel`) and the notebook widget's controls (:mod:`mspp.viewer.notebook`).
The choices of a string setting are those of its ``Literal[...]`` annotation unless the
declaration gives them (a tuple, or a function returning them, for choices known elsewhere such
as the method registry).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from .errors import InputError

__all__ = [
    "AUTO",
    "Setting",
    "check_box",
    "check_colour",
    "check_plane",
    "check_vec3",
    "describe",
    "setting",
    "specs",
    "validate",
]

Kind = Literal["int", "float", "bool", "choice", "colour", "vec3", "box", "planes"]
AUTO = "auto"
"""The word a setting declared with ``auto=True`` takes instead of a number."""
KINDS = typing.get_args(Kind)

_METADATA = "mspp.setting"
# a setting's kind from its default (bool before int: True is an int)
_INFERRED = ((bool, "bool"), (int, "int"), (float, "float"), (str, "choice"), (tuple, "vec3"))


def check_vec3(value: Sequence[float], name: str) -> tuple[float, float, float]:
    """Three finite numbers, else :class:`InputError` naming ``name``."""
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers, got {value!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise InputError(f"{name} must be three finite numbers, got {value!r}")
    return v  # type: ignore[return-value]


def check_colour(value: Sequence[float], name: str) -> tuple[float, float, float]:
    """An sRGB colour: three numbers in [0, 1], else :class:`InputError` naming ``name``."""
    v = check_vec3(value, name)
    if not all(0.0 <= x <= 1.0 for x in v):
        raise InputError(f"{name} components must lie in [0, 1], got {value!r}")
    return v


def _finite(value: Sequence[float], count: int, name: str, what: str) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {what}, got {value!r}") from None
    if len(v) != count or not all(math.isfinite(x) for x in v):
        raise InputError(f"{name} must be {what}, got {value!r}")
    return v


def check_box(value: Sequence[float], name: str) -> tuple[float, ...]:
    """A sub-box as fractions of the box, ``(x0, x1, y0, y1, z0, z1)`` with ``0 <= lo < hi
    <= 1`` on each axis, else :class:`InputError` naming ``name``."""
    v = _finite(value, 6, name, "six numbers X0,X1,Y0,Y1,Z0,Z1")
    for axis, lo, hi in zip("xyz", v[0::2], v[1::2], strict=True):
        if not 0.0 <= lo < hi <= 1.0:
            raise InputError(
                f"{name} must have 0 <= {axis}0 < {axis}1 <= 1 (fractions of the box),"
                f" got {axis} {describe(lo)},{describe(hi)}"
            )
    return v


def check_plane(value: Sequence[float], name: str) -> tuple[float, float, float, float]:
    """A plane ``(nx, ny, nz, d)``: four finite numbers with a non-zero normal, else
    :class:`InputError` naming ``name``."""
    v = _finite(value, 4, name, "four numbers NX,NY,NZ,D")
    if math.hypot(*v[:3]) < 1e-9:
        raise InputError(f"{name}: the plane's normal NX,NY,NZ must not be zero, got {value!r}")
    return v  # type: ignore[return-value]


def describe(value: object) -> str:
    """A value as help texts show it: ``0.995``, ``256``, ``1,-1,-1``, ``mspp``."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        if value and all(isinstance(x, tuple) for x in value):  # planes: one per group
            return " ".join(describe(x) for x in value)
        return ",".join(describe(x) for x in value)
    return str(value)


def _one_of(choices: Sequence[str]) -> str:
    return ", ".join(choices)


@dataclasses.dataclass(frozen=True)
class Setting:
    """The declaration of one setting.

    Parameters
    ----------
    default : object
        The field's default value (``None`` for an optional setting such as the camera's
        distance).
    kind : {"int", "float", "bool", "choice", "colour", "vec3", "box", "planes"}, optional
        Inferred from the default (a ``str`` default is a choice, a tuple a ``vec3``); give it
        for ``colour`` (sRGB in [0, 1]), ``box`` (a sub-box as fractions of the box,
        ``x0, x1, y0, y1, z0, z1``), ``planes`` (a tuple of planes ``(nx, ny, nz, d)``, at most
        ``hi`` of them; its flag is repeated, once a plane) and for a ``None`` default.
    lo, hi : float, optional
        Inclusive bounds of a number (``planes``: ``hi`` is the most planes).
    positive : bool
        A number that must be greater than 0.
    nonzero : bool
        A ``vec3`` that must not be the zero vector.
    choices : tuple of str or callable, optional
        A choice's values (default: those of the field's ``Literal`` annotation); a callable is
        asked each time (the method registry).
    label : str, optional
        The name in messages and UI labels (default: the field name).
    unit : str
        Appended to a range in messages (``degrees``).
    flag, metavar, help : str, optional
        The command-line option. ``help`` may name ``{default}``, ``{lo}`` and ``{hi}``. A
        ``bool`` flag is a switch that sets the opposite of the default (``--no-shadows``).
    flag_value : object, optional
        For a choice: the flag is a switch that sets this value (``--orthographic``).
    auto : bool
        A number that may also be the word ``"auto"`` (the default of ``slices``, the slices
        per pass and the light size): the value is then worked out for each frame by the
        planner (:mod:`mspp.planner`) from the volume, the method or the image.
    ui : tuple of float, optional
        A UI slider's range where it is narrower than ``lo..hi`` (slices 16..1024).
    key : str, optional
        The viewer's ``set`` name (default: the field name).
    name : str
        The field's name; filled in by :func:`specs`.
    """

    default: Any
    kind: Kind | None = None
    lo: float | None = None
    hi: float | None = None
    positive: bool = False
    nonzero: bool = False
    choices: tuple[str, ...] | Callable[[], Sequence[str]] | None = None
    label: str | None = None
    unit: str = ""
    flag: str | None = None
    metavar: str | None = None
    help: str | None = None
    flag_value: Any = None
    auto: bool = False
    ui: tuple[float, float] | None = None
    key: str | None = None
    name: str = ""

    def __post_init__(self) -> None:
        kind = self.kind
        if kind is None:
            kind = next((k for t, k in _INFERRED if isinstance(self.default, t)), None)
            if kind is None:
                raise TypeError(f"give the kind of a setting whose default is {self.default!r}")
            object.__setattr__(self, "kind", kind)
        if kind not in KINDS:
            raise TypeError(f"setting kind must be one of {_one_of(KINDS)}, got {kind!r}")

    def field(self) -> Any:
        """The ``dataclasses.field`` that declares this setting (typed ``Any``, so that
        ``slices: int = Setting(...).field()`` type-checks)."""
        return dataclasses.field(default=self.default, metadata={_METADATA: self})

    # -- what consumers read -----------------------------------------------------------------

    @property
    def title(self) -> str:
        """The name in messages: ``label``, else the field name."""
        return self.label or self.name

    @property
    def ui_label(self) -> str:
        """The name a UI shows: the message name with spaces (``slices per pass``)."""
        return self.title.replace("_", " ")

    @property
    def set_key(self) -> str:
        """The viewer's ``set`` name."""
        return self.key or self.name

    @property
    def optional(self) -> bool:
        """Whether ``None`` is a value (the default is ``None``)."""
        return self.default is None

    @property
    def is_switch(self) -> bool:
        """Whether the flag takes no value (a ``bool``, or a choice with a ``flag_value``)."""
        return self.kind == "bool" or self.flag_value is not None

    @property
    def switch_value(self) -> Any:
        """The value a switch flag sets: ``flag_value``, or the opposite of a bool default."""
        return (not self.default) if self.kind == "bool" else self.flag_value

    @property
    def dest(self) -> str | None:
        """The argparse destination of the flag (``--light-dir`` -> ``light_dir``)."""
        return None if self.flag is None else self.flag.lstrip("-").replace("-", "_")

    def choice_list(self) -> tuple[str, ...]:
        """A choice's values (asked from a callable each time)."""
        c = self.choices
        return tuple(c() if callable(c) else c or ())

    def ui_range(self) -> tuple[float, float] | None:
        """A slider's range: ``ui``, else ``lo..hi`` (``None`` for an unbounded number)."""
        if self.ui is not None:
            return self.ui
        if self.lo is None or self.hi is None:
            return None
        return self.lo, self.hi

    def help_text(self) -> str | None:
        """``help`` with ``{default}``, ``{lo}`` and ``{hi}`` filled in."""
        if self.help is None:
            return None
        return self.help.format(
            default=describe(self.default), lo=describe(self.lo), hi=describe(self.hi)
        )

    # -- validation ---------------------------------------------------------------------------

    def check(self, value: Any, name: str | None = None) -> Any:
        """``value`` converted to the setting's type (``int``, ``float``, a tuple of 3 floats),
        or :class:`InputError` naming ``name`` (default :attr:`title`) and the range."""
        name = name or self.title
        if value is None and self.optional:
            return None
        if self.auto and isinstance(value, str) and value == AUTO:
            return AUTO
        kind = self.kind
        if kind == "bool":
            return bool(value)
        if kind == "choice":
            choices = self.choice_list()
            if value not in choices:
                raise InputError(f"unknown {name} {value!r}; choose one of {_one_of(choices)}")
            return value
        if kind in ("vec3", "colour"):
            v = check_colour(value, name) if kind == "colour" else check_vec3(value, name)
            if self.nonzero and math.hypot(*v) < 1e-9:
                raise InputError(f"{name} must not be zero")
            return v
        if kind == "box":
            return check_box(value, name)
        if kind == "planes":
            return self._check_planes(value, name)
        return self._check_number(value, name)

    def _check_planes(self, value: Any, name: str) -> tuple[tuple[float, ...], ...]:
        if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
            raise InputError(f"{name} must be a sequence of planes NX,NY,NZ,D, got {value!r}")
        if len(value) and not isinstance(value[0], Sequence | np.ndarray):
            value = [value]  # one plane
        if self.hi is not None and len(value) > self.hi:
            raise InputError(f"{name}: at most {describe(self.hi)} planes, got {len(value)}")
        return tuple(check_plane(p, name) for p in value)

    def range_text(self) -> str:
        """The range as messages give it: ``[lo, hi]`` (and the unit)."""
        unit = f" {self.unit}" if self.unit else ""
        return f"[{describe(self.lo)}, {describe(self.hi)}]{unit}"

    def _out_of_range(self, v: float) -> bool:
        return (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi)

    def _check_number(self, value: Any, name: str) -> int | float:
        auto = f" or {AUTO}" if self.auto else ""
        if self.kind == "int":
            integer = not isinstance(value, bool) and isinstance(value, (int, np.integer))
            if not integer or self._out_of_range(value):
                raise InputError(
                    f"{name} must be an integer in {self.range_text()}{auto}, got {value!r}"
                )
            return int(value)
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InputError(f"{name} must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise InputError(f"{name} must be finite, got {value!r}")
        if self.positive and not v > 0:
            raise InputError(f"{name} must be positive, got {value!r}")
        if self._out_of_range(v):
            raise InputError(f"{name} must lie in {self.range_text()}, got {value!r}")
        return v


def setting(default: Any, **kwargs: Any) -> Any:
    """Declare a dataclass field as a setting: ``Setting(default, **kwargs).field()``."""
    return Setting(default, **kwargs).field()


@functools.cache
def specs(cls: type) -> dict[str, Setting]:
    """The settings declared on the dataclass ``cls``, by field name, in field order; each with
    its ``name`` set and a choice's values taken from its ``Literal`` annotation where the
    declaration does not give them."""
    hints = typing.get_type_hints(cls)
    out: dict[str, Setting] = {}
    for f in dataclasses.fields(cls):
        spec = f.metadata.get(_METADATA)
        if spec is None:
            continue
        spec = dataclasses.replace(spec, name=f.name)
        if spec.kind == "choice" and spec.choices is None:
            choices = typing.get_args(hints[f.name])
            if not choices:
                raise TypeError(f"{cls.__name__}.{f.name}: give choices or a Literal type")
            spec = dataclasses.replace(spec, choices=choices)
        out[f.name] = spec
    return out


def validate(obj: object) -> None:
    """Check and convert every declared setting of the dataclass instance ``obj`` in place
    (frozen or not): :class:`InputError` for the first value out of its declaration."""
    for name, spec in specs(type(obj)).items():
        object.__setattr__(obj, name, spec.check(getattr(obj, name)))
