"""What a benchmark renders: cases (a method with its slices per pass and shadows) grouped into
tables of slice counts, among them the paper's Tables 1 and 2 with its published figures.

Nothing here touches the GPU; :mod:`mspp.bench.runner` renders the cases.
"""

from __future__ import annotations

import string
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import InputError
from ..methods import METHODS

__all__ = [
    "DEFAULT_SLICES",
    "OTHER_TABLES",
    "OVERHEAD_TABLE",
    "PAPER_TABLES",
    "Case",
    "Table",
    "custom_table",
    "paper_table",
]

DEFAULT_SLICES = (16, 32, 64, 128, 256, 512)
"""Slice counts of a custom run: the paper's, 16 to 512 by powers of two."""


@dataclass(frozen=True)
class Case:
    """One row of a table: a method, its slices per pass and whether shadows are on.

    Parameters
    ----------
    label : str
        The row's letter (the paper's case name for its tables).
    method : str
        A name in :data:`mspp.methods.METHODS`.
    slices_per_pass : int
        ``n`` for multi-slice methods (1 for the others).
    shadows : bool
        Volume shadows (always off for methods that cast none).
    light_divisor : int
        The light buffer's side is the run's ``--light-size`` over this (1: as given); a
        cheaper, blurrier light buffer, whose quality cost is in docs/illumination.md.
    """

    label: str
    method: str
    slices_per_pass: int = 1
    shadows: bool = True
    light_divisor: int = 1

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        m = METHODS[self.method]
        if not m.multi_slice:
            object.__setattr__(self, "slices_per_pass", 1)
        if not m.casts_shadows:
            object.__setattr__(self, "shadows", False)
        if self.light_divisor < 1:
            raise InputError(f"light_divisor must be >= 1, got {self.light_divisor}")

    @property
    def description(self) -> str:
        """The paper's wording: "half-angle slicing", "MSPP with 4 slices per pass"."""
        if self.method == "mspp":
            text = f"MSPP with {self.slices_per_pass} slices per pass"
        elif self.method == "mspp-fused":
            text = f"fused MSPP with {self.slices_per_pass} slices per pass"
        elif self.method == "mip":
            text = "maximum intensity projection (view-aligned)"
        else:
            text = f"{self.method} slicing"
        if self.light_divisor > 1:
            text += f", light buffer 1/{self.light_divisor} the side"
        return text

    @property
    def key(self) -> str:
        """A short stable name: ``half-angle``, ``mspp-4``, ``mspp-fused-16-light/2``."""
        key = self.method
        if METHODS[self.method].multi_slice:
            key = f"{self.method}-{self.slices_per_pass}"
        if self.light_divisor > 1:
            key += f"-light/{self.light_divisor}"
        return key


@dataclass(frozen=True)
class Table:
    """Cases measured at a list of slice counts, laid out like the paper's tables.

    Parameters
    ----------
    key : str
        ``"1"`` and ``"2"`` for the paper's tables, ``"custom"`` otherwise.
    title : str
        The caption.
    cases : tuple of Case
        The rows.
    slices : tuple of int
        The columns.
    paper : dict, optional
        The paper's average times in ms by case label, one per slice count of ``slices``.
    """

    key: str
    title: str
    cases: tuple[Case, ...]
    slices: tuple[int, ...]
    paper: dict[str, tuple[float, ...]] | None = None

    @property
    def shadows(self) -> bool | None:
        """True or False when all cases agree, None for a mixed table."""
        values = {c.shadows for c in self.cases}
        return values.pop() if len(values) == 1 else None

    def case(self, key: str) -> Case | None:
        """The first case whose :attr:`Case.key` is ``key``."""
        return next((c for c in self.cases if c.key == key), None)


def _labelled(specs: Sequence[tuple]) -> tuple[Case, ...]:
    """Cases lettered A, B, ... from ``(method, n, shadows[, light_divisor])``."""
    if len(specs) > len(string.ascii_uppercase):
        raise InputError(f"a table has at most 26 cases, got {len(specs)}")
    return tuple(
        Case(label, *spec) for label, spec in zip(string.ascii_uppercase, specs, strict=False)
    )


# The paper's Tables 1 and 2 (Luo, Lin, Zhang 2021, Engine; average ms per frame on their GPU).
_TABLE1 = Table(
    key="1",
    title="Table 1: without shadows",
    cases=_labelled(
        [
            ("view-aligned", 1, False),
            ("half-angle", 1, False),
            ("mspp", 4, False),
            ("mspp", 8, False),
            ("mspp", 16, False),
        ]
    ),
    slices=(16, 32, 64, 128, 256, 512),
    paper={
        "A": (1.00, 1.04, 1.05, 1.06, 1.15, 1.61),
        "B": (1.25, 1.77, 2.78, 4.81, 9.58, 19.34),
        "C": (1.05, 1.06, 1.34, 1.85, 2.87, 5.28),
        "D": (1.06, 1.06, 1.10, 1.33, 1.85, 2.93),
        "E": (1.08, 1.07, 1.15, 1.33, 1.69, 2.30),
    },
)
_TABLE2 = Table(
    key="2",
    title="Table 2: with volume shadows",
    cases=_labelled([("half-angle", 1, True)] + [("mspp", n, True) for n in range(2, 7)]),
    slices=(32, 64, 128, 256, 512),
    paper={
        "A": (2.84, 4.69, 8.93, 19.13, 41.70),
        "B": (1.87, 3.04, 5.25, 10.24, 19.52),
        "C": (1.54, 2.29, 3.45, 7.01, 12.22),
        "D": (1.47, 2.08, 3.34, 5.81, 10.62),
        "E": (1.62, 2.42, 3.91, 6.95, 14.71),
        "F": (1.80, 2.72, 4.41, 7.77, 13.86),
    },
)
PAPER_TABLES: dict[str, Table] = {"1": _TABLE1, "2": _TABLE2}
"""The paper's tables by number."""

FUSED_TABLE = Table(
    key="fused",
    title="Fused MSPP and the speed frontier (shadows on, then off)",
    cases=_labelled(
        [
            ("half-angle", 1, True),
            ("mspp", 4, True),
            ("mspp-fused", 8, True),
            ("mspp-fused", 16, True),
            ("mspp-fused", 32, True),
            ("view-aligned", 1, False),
            ("mspp", 16, False),
            ("mspp-fused", 32, False),
            ("mspp-fused", 16, True, 2),
        ]
    ),
    slices=(128, 256, 512),
)
"""Beyond the paper (ALGORITHMS.md §7): fused MSPP against half-angle and MSPP with shadows,
the best unshadowed cases for the shadow overhead, and fused MSPP with a light buffer of half
the side (a quarter of the light samples; its quality cost is measured in
docs/illumination.md)."""


OVERHEAD_TABLE = Table(
    key="overhead",
    title="CPU cost per pass (8x8 image and light buffer)",
    cases=_labelled(
        [
            ("half-angle", 1, True),
            ("mspp", 4, True),
            ("mspp", 8, True),
            ("mspp-fused", 16, True),
            ("view-aligned", 1, False),
        ]
    ),
    slices=(512,),
)
"""Every method at a size where the GPU does almost nothing, so a frame costs what its passes cost
the CPU (:mod:`mspp.bench.overhead`); the shadowed methods with shadows on."""

OTHER_TABLES: dict[str, Table] = {"fused": FUSED_TABLE, "overhead": OVERHEAD_TABLE}
"""The tables beyond the paper's, by key."""


def paper_table(key: str, slices: Sequence[int] | None = None) -> Table:
    """The paper's Table ``key`` (``"1"`` or ``"2"``) or one of :data:`OTHER_TABLES`,
    optionally at other slice counts.

    With other slice counts the paper's figures are kept only for the counts it has.
    """
    if str(key) in OTHER_TABLES:
        table = OTHER_TABLES[str(key)]
    else:
        try:
            table = PAPER_TABLES[str(key)]
        except KeyError:
            raise InputError(f"the paper has Tables 1 and 2, not {key!r}") from None
    if slices is None:
        return table
    slices = tuple(slices)
    paper = {
        label: tuple(
            values[table.slices.index(n)] if n in table.slices else float("nan") for n in slices
        )
        for label, values in (table.paper or {}).items()
    }
    return Table(table.key, table.title, table.cases, slices, paper)


def custom_table(
    methods: Sequence[str] | None,
    slices_per_pass: Sequence[int] | None,
    shadows: bool,
    slices: Sequence[int] = DEFAULT_SLICES,
) -> Table:
    """Cases from a list of methods and of MSPP slices per pass.

    Parameters
    ----------
    methods : sequence of str, optional
        Default: the paper's for the shadow mode (half-angle and mspp with shadows; view-aligned,
        half-angle and mspp without).
    slices_per_pass : sequence of int, optional
        One MSPP case per entry. Default: the paper's (2..6 with shadows, 4, 8, 16 without).
    shadows : bool
        Shadows on or off for every case.
    slices : sequence of int
        The slice counts (columns).
    """
    paper = PAPER_TABLES["2" if shadows else "1"]
    if methods is None:
        methods = list(dict.fromkeys(c.method for c in paper.cases))
    if slices_per_pass is None:
        slices_per_pass = [c.slices_per_pass for c in paper.cases if c.method == "mspp"]
    specs: list[tuple[str, int, bool]] = []
    for name in dict.fromkeys(methods):
        if name not in METHODS:
            raise InputError(f"unknown method {name!r}; choose one of {', '.join(METHODS)}")
        if METHODS[name].multi_slice:
            specs += [(name, n, shadows) for n in dict.fromkeys(slices_per_pass)]
        else:
            specs.append((name, 1, shadows))
    mode = "with volume shadows" if shadows else "without shadows"
    return Table("custom", f"Custom cases {mode}", _labelled(specs), tuple(slices))
