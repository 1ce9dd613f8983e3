"""matplotlib colour-map names as transfer functions: the map's colours over ``s`` in [0, 1]
and a linear opacity ramp (:data:`RAMP`).

Built in, with or without matplotlib (which is an optional dependency: the ``plot``, ``bench``
and ``test`` extras): ``viridis``, ``plasma``, ``inferno``, ``magma`` (their 256 entries to 16 bits,
``data/colormaps.json``, written by ``tools/colormap_table.py``) and ``gray`` / ``grey``
(black to white). These give the same function whether matplotlib is installed or not. Any
other name matplotlib registers (``cividis``, ``bone``, ``hot``, ``turbo``, ``coolwarm``...)
is asked of matplotlib when it is installed; without it such a name is an error that says
so. ``NAME_r`` reverses a map, as in matplotlib.

A map's 256 colours become the fewest colour points whose linear interpolation stays within
half an 8-bit step of every entry (:func:`simplify`), so the function stays small in JSON and
editable in the viewer.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

import numpy as np

BUILTIN = ("viridis", "plasma", "inferno", "magma", "gray", "grey")
"""The colour maps known without matplotlib."""

RAMP = ((0.0, 0.0), (1.0, 0.35))
"""The opacity of a colour map's function: linear from 0 at ``s = 0`` to that of the
``grayscale`` preset at ``s = 1`` (per reference step)."""

TOLERANCE = 0.5 / 255
"""How far the colour points' interpolation may leave a map's entries (sRGB)."""


@cache
def _table() -> dict[str, str]:
    text = resources.files("mspp.data").joinpath("colormaps.json").read_text()
    return json.loads(text)


def _builtin(name: str) -> np.ndarray | None:
    if name in ("gray", "grey"):
        return np.repeat(np.linspace(0.0, 1.0, 256)[:, None], 3, axis=1)
    hexes = _table().get(name)
    if hexes is None:
        return None
    raw = np.frombuffer(bytes.fromhex(hexes), dtype=">u2")
    return raw.reshape(-1, 3) / 65535.0


def _matplotlib(name: str) -> np.ndarray | None:
    try:
        import matplotlib
    except ImportError:
        return None
    try:
        cmap = matplotlib.colormaps[name]
    except KeyError:
        return None
    return np.asarray(cmap(np.linspace(0.0, 1.0, cmap.N)))[:, :3]


def have_matplotlib() -> bool:
    """Whether matplotlib can be imported (for colour maps beyond :data:`BUILTIN`)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def colors(name: str) -> np.ndarray | None:
    """The colour map ``name`` as ``(N, 3)`` sRGB in [0, 1] at ``s = i / (N - 1)``, or None when
    no such map is known (here, or to matplotlib where it is installed)."""
    base, reverse = (name[:-2], True) if name.endswith("_r") else (name, False)
    rgb = _builtin(base)
    if rgb is None:
        rgb = _matplotlib(name)
        reverse = False  # matplotlib knows its own reversed maps
    if rgb is None:
        return None
    return rgb[::-1] if reverse else rgb


def simplify(rgb: np.ndarray, tol: float = TOLERANCE) -> list[tuple[float, float, float, float]]:
    """Colour points ``(s, r, g, b)`` for ``rgb`` (``(N, 3)`` at ``s = i / (N - 1)``): from each
    kept point, the farthest entry whose straight line to it passes within ``tol`` of every
    entry between them comes next."""
    n = len(rgb)
    s = np.linspace(0.0, 1.0, n)
    keep = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        for k in range(i + 2, n):
            t = (s[i + 1 : k] - s[i]) / (s[k] - s[i])
            line = rgb[i] + t[:, None] * (rgb[k] - rgb[i])
            if np.abs(line - rgb[i + 1 : k]).max() > tol:
                break
            j = k
        keep.append(j)
        i = j
    return [(float(s[i]), *(float(np.clip(c, 0.0, 1.0)) for c in rgb[i])) for i in keep]


def known(name: str) -> bool:
    """Whether ``name`` is a colour map here (built in, or matplotlib's where installed)."""
    return colors(name) is not None


def unknown_hint() -> str:
    """What the error for an unknown name says about colour maps."""
    names = ", ".join(n for n in BUILTIN if n != "grey")
    if have_matplotlib():
        return f"or a matplotlib colour map ({names}, cividis, bone, ...)"
    return (
        f'or a colour map ({names}; matplotlib\'s others need matplotlib: pip install "mspp[plot]")'
    )


@cache
def points(name: str) -> tuple[tuple, tuple] | None:
    """The colour and opacity points of the colour map ``name``'s transfer function, or None
    when ``name`` is no colour map."""
    rgb = colors(name)
    if rgb is None:
        return None
    return tuple(simplify(rgb)), RAMP
