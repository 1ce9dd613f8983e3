"""Import of ParaView's exported colour maps (``Export color map`` / preset JSON).

ParaView writes a list of presets, each with ``Name``, ``ColorSpace``, ``RGBPoints``
``[x, r, g, b, ...]`` and optionally ``Points`` ``[x, opacity, midpoint, sharpness, ...]`` (the
scalar opacity function). Its ``x`` are data values. mspp keeps them: the imported
:class:`~mspp.scene.TransferFunction` spans ``s`` in [0, 1] over the colour points' data range
``[x_min, x_max]`` and records it as ``data_range``; ``mspp render --tf`` uses that range as the
value window unless ``--window`` is given (then the map is stretched onto that window, as
ParaView's "rescale to data range" does).

- Opacity points outside the colour range are clipped to it; without ``Points`` the opacity
  ramps linearly from 0 to 1 over the range.
- Midpoint and sharpness are honoured by sampling ParaView's curve (vtkPiecewiseFunction).
- Colours are interpolated in RGB whatever ``ColorSpace`` says (Diverging, Lab and HSV maps
  are close to, not equal to, ParaView's); ``NanColor`` and annotations are ignored.
- Opacities are taken as mspp's per-reference-step opacities (ParaView's unit distance equal
  to one voxel of the largest axis).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .scene import TransferFunction


def is_paraview(obj) -> bool:
    """True for ParaView's JSON: a list of presets, or one preset with ``RGBPoints``."""
    if isinstance(obj, list):
        return bool(obj) and all(isinstance(p, dict) for p in obj)
    return isinstance(obj, dict) and "RGBPoints" in obj


def _piecewise(x1, y1, x2, y2, mid, sharp, t) -> np.ndarray:
    """ParaView's segment curve between (x1, y1) and (x2, y2) at data values ``t``."""
    u = (t - x1) / (x2 - x1) if x2 > x1 else np.zeros_like(t)
    mid = min(max(mid, 1e-5), 1 - 1e-5)
    u = np.where(u < mid, 0.5 * u / mid, 0.5 + 0.5 * (u - mid) / (1 - mid))
    if sharp > 0.99:
        return np.where(u < 0.5, y1, y2)
    if sharp < 0.01:
        return (1 - u) * y1 + u * y2
    p = 1 + 10 * sharp
    u = np.where(u < 0.5, 0.5 * (2 * u) ** p, 1 - 0.5 * (2 * (1 - u)) ** p)
    uu, uuu = u * u, u * u * u
    h1, h2 = 2 * uuu - 3 * uu + 1, -2 * uuu + 3 * uu
    h3, h4 = uuu - 2 * uu + u, uuu - uu
    slope = (1 - sharp) * (y2 - y1)
    y = h1 * y1 + h2 * y2 + h3 * slope + h4 * slope
    return np.clip(y, min(y1, y2), max(y1, y2))


def _numbers(preset: dict, key: str, stride: int, name: str) -> np.ndarray:
    v = preset.get(key)
    try:
        a = np.asarray(v, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise InputError(f"ParaView colour map {name!r}: {key} must be numbers") from None
    if a.size == 0 or a.size % stride or not np.all(np.isfinite(a)):
        raise InputError(
            f"ParaView colour map {name!r}: {key} must be a non-empty list of {stride}-tuples"
        )
    return a.reshape(-1, stride)


def from_paraview(obj, name: str | None = None) -> TransferFunction:
    """A :class:`TransferFunction` from ParaView's JSON (already parsed).

    Parameters
    ----------
    obj : list or dict
        The exported file's content.
    name : str, optional
        Which preset of the list (default: the first).
    """
    presets = obj if isinstance(obj, list) else [obj]
    if name is not None:
        presets = [p for p in presets if p.get("Name") == name]
        if not presets:
            raise InputError(f"no ParaView colour map named {name!r} in the file")
    preset = presets[0] if presets else None
    if not isinstance(preset, dict) or "RGBPoints" not in preset:
        raise InputError("ParaView colour map JSON needs a preset with RGBPoints")
    label = str(preset.get("Name", "paraview"))
    rgb = _numbers(preset, "RGBPoints", 4, label)
    rgb = rgb[np.argsort(rgb[:, 0], kind="stable")]
    if not np.all((rgb[:, 1:] >= 0) & (rgb[:, 1:] <= 1)):
        raise InputError(f"ParaView colour map {label!r}: colours must lie in [0, 1]")
    lo, hi = float(rgb[0, 0]), float(rgb[-1, 0])
    if not hi > lo:
        hi = lo + 1.0
    if "Points" in preset:
        pts = _numbers(preset, "Points", 4, label)
        pts = pts[np.argsort(pts[:, 0], kind="stable")]
        if not np.all((pts[:, 1] >= 0) & (pts[:, 1] <= 1)):
            raise InputError(f"ParaView colour map {label!r}: opacities must lie in [0, 1]")
    else:
        pts = np.array([[lo, 0.0, 0.5, 0.0], [hi, 1.0, 0.5, 0.0]])
    opacity = _opacity_points(pts, lo, hi)
    color = [(float((x - lo) / (hi - lo)), *map(float, c)) for x, *c in rgb]
    color = [(min(max(s, 0.0), 1.0), r, g, b) for s, r, g, b in color]
    return TransferFunction(color=color, opacity=opacity, name=label, data_range=(lo, hi))


def _opacity_points(pts: np.ndarray, lo: float, hi: float) -> list[tuple[float, float]]:
    """Sample ParaView's piecewise opacity onto ``s`` over ``[lo, hi]``."""
    out: list[tuple[float, float]] = []

    def value_at(x: float) -> float:
        if x <= pts[0, 0]:
            return float(pts[0, 1])
        if x >= pts[-1, 0]:
            return float(pts[-1, 1])
        i = int(np.searchsorted(pts[:, 0], x, side="right")) - 1
        x1, y1, mid, sharp = pts[i]
        x2, y2 = pts[i + 1, :2]
        return float(_piecewise(x1, y1, x2, y2, mid, sharp, np.array([x]))[0])

    xs = [lo, hi, *[float(x) for x in pts[:, 0] if lo < x < hi]]
    for i in range(len(pts) - 1):
        x1, _, mid, sharp = pts[i]
        x2 = pts[i + 1, 0]
        if (abs(mid - 0.5) > 1e-6 or sharp > 1e-6) and x2 > x1:
            xs.extend(np.linspace(x1, x2, 33)[1:-1].tolist())  # curved: sample it
    for x in sorted(set(x for x in xs if lo <= x <= hi)):
        out.append((float((x - lo) / (hi - lo)), value_at(x)))
    if math.isclose(out[-1][0], 1.0):
        out[-1] = (1.0, out[-1][1])
    return out
