"""Scene description: plain dataclasses with validation and no GL objects (ALGORITHMS.md §1-2).

`Volume`, `TransferFunction`, `Camera`, the lights (`DirectionalLight`, `PointLight`),
`Illumination` and `RenderSettings` hold only state. The fields a user sets are declared once,
as :class:`~mspp.settings.Setting` s (type, range or choices, default, help, flag, UI range),
and validated from those declarations; the CLI, the viewer and the notebook derive their options
and controls from the same declarations.
The renderer maps them onto GPU resources. Everything here is NumPy and can be used, compared and
serialised without an OpenGL context.

Colours a user gives (transfer-function colours, light colour, background) are sRGB values in
[0, 1], as a colour picker shows them; the renderer works in linear RGB (`srgb_to_linear`) and
converts the final image back to sRGB.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .errors import InputError
from .settings import AUTO, check_vec3, setting, validate
import itertools

__all__ = [
    "Camera",
    "DirectionalLight",
    "Illumination",
    "Light",
    "PointLight",
    "RenderSettings",
    "TransferFunction",
    "Volume",
    "linear_to_srgb",
    "srgb_to_linear",
]

Vec3 = tuple[float, float, float]


def srgb_to_linear(c: np.ndarray | Sequence[float]) -> np.ndarray:
    """Convert sRGB values in [0, 1] to linear RGB (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: np.ndarray | Sequence[float]) -> np.ndarray:
    """Convert linear RGB values in [0, 1] to sRGB (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1.0 / 2.4) - 0.055)


# --------------------------------------------------------------------------------------------
# Volume
# --------------------------------------------------------------------------------------------

_SLAB = 1 << 22
"""Voxels per piece when scanning a volume: no full-size temporary."""


def _pieces(data: np.ndarray):
    """``data`` as 1-D float64 pieces of about :data:`_SLAB` voxels, finite values only."""
    nz = data.shape[0]
    per = max(1, _SLAB // max(1, data.shape[1] * data.shape[2]))
    for k in range(0, nz, per):
        slab = np.asarray(data[k : k + per])
        if slab.dtype.kind == "f":
            slab = slab[np.isfinite(slab)]
        yield slab.reshape(-1)


def finite_range(data: np.ndarray) -> tuple[float, float]:
    """``(min, max)`` of the finite values of ``data``; ``(nan, nan)`` when there are none."""
    stats = getattr(data, "stats", None)  # a lazy array: from its one pass
    if stats is not None:
        return stats().range
    lo, hi = math.inf, -math.inf
    for piece in _pieces(data):
        if piece.size:
            lo, hi = min(lo, float(piece.min())), max(hi, float(piece.max()))
    return (lo, hi) if lo <= hi else (math.nan, math.nan)


def span_map(lo: float, hi: float, scale: float = 1.0, offset: float = 0.0) -> tuple[float, float]:
    """``(a, b)`` with ``s = x * a + b`` equal to ``(x * scale + offset - lo) / (hi - lo)``,
    computed from halved terms so that a window spanning most of float64 (``hi - lo``
    overflowing, as for -1e308..1e308) maps correctly."""
    half = hi / 2 - lo / 2
    return (scale / 2) / half, (offset / 2 - lo / 2) / half


def constant_width(value: float) -> float:
    """The width of a constant volume's window: 1, or ``|value| / 1024`` where 1 is below the
    resolution of ``value`` (float64 beyond 2**53, float32 on the GPU beyond a few thousand)."""
    return max(1.0, abs(value) * 2.0**-10)


def pow2_scale(lo: float, hi: float) -> float:
    """A power of two that brings values in ``[lo, hi]`` to magnitudes of about 1 when their
    largest magnitude lies outside ``[2**-64, 2**64]`` (else 1): float64 data beyond float32's
    range (or below its normal numbers) reaches the GPU scaled, exactly, instead of clipped."""
    big = max(abs(lo), abs(hi))
    if big == 0 or 2.0**-64 <= big <= 2.0**64:
        return 1.0
    # big * 2**-shift in [1, 2); 2**shift itself stays finite (float64 tops out at 2**1024)
    shift = min(max(math.frexp(big)[1] - 1, -1000), 1000)
    return 2.0**-shift


def value_histogram(
    values: np.ndarray, lo: float, hi: float, bins: int
) -> tuple[np.ndarray, np.ndarray]:
    """Counts of the finite ``values`` in ``bins`` equal bins over ``[lo, hi]`` (``hi > lo``),
    and the ``bins + 1`` edges.

    The values are mapped onto [0, 1] in float64 from halved terms (``hi / 2 - lo / 2`` is
    finite for any finite ``lo``, ``hi``, and ``hi`` maps onto 1 exactly) before they are
    counted: NumPy's own histogram computes in the data's type, and overflows (float16 over
    -60000..60000) or fails (float64 over -1e308..1e308) at the ends of a type's range.
    """
    half = hi / 2 - lo / 2
    counts = np.zeros(bins, dtype=np.int64)
    flat = np.asarray(values).reshape(-1)
    span = hi - lo
    if flat.dtype.kind in "ui" and span < 2**20 and float(lo).is_integer():
        # integers over a modest span: count each value once, then give each its bin
        per_value = np.bincount(flat.astype(np.intp) - int(lo))
        which = np.minimum((np.arange(per_value.size) / span * bins).astype(np.intp), bins - 1)
        np.add.at(counts, which, per_value)
        return counts, _edges(lo, hi, bins)
    for i in range(0, flat.size, _SLAB):
        v = flat[i : i + _SLAB].astype(np.float64)
        v = v[np.isfinite(v)]
        counts += np.histogram((v / 2 - lo / 2) / half, bins=bins, range=(0.0, 1.0))[0]
    return counts, _edges(lo, hi, bins)


def _edges(lo: float, hi: float, bins: int) -> np.ndarray:
    u = np.linspace(0.0, 1.0, bins + 1)
    edges = lo * (1 - u) + hi * u
    edges[0], edges[-1] = lo, hi
    return edges


@dataclass(eq=False)
class Volume:
    """A scalar volume.

    Parameters
    ----------
    data : numpy.ndarray or mspp.lazy.LazyArray
        Three-dimensional array indexed ``[z][y][x]`` (x varies fastest), of a real number
        type or bool (a mask: viewed as 0 / 1 uint8); or a lazy view of a zarr, dask or
        xarray array (:func:`mspp.lazy.lazy_volume`), read brick by brick where frames need
        it.
    spacing : tuple of float
        Voxel size ``(sx, sy, sz)``, all positive. Shapes the box (ALGORITHMS.md §1).
    window : tuple of float or str, optional
        Value window ``(lo, hi)`` mapped onto ``s in [0, 1]``, or ``"auto"``, ``"full"`` (the
        data's min..max) or a preset name (:data:`mspp.windows.WINDOW_PRESETS`), resolved to
        numbers here. Default (``None``): ``auto``, :meth:`suggested_window`, as the CLI, the
        viewer and the notebook use.
    name : str
        A label for messages and statistics (the file name when loaded).
    meta : dict of str to str
        What the reader found out (``format``, ``orientation``, ``modality``, ``rescale``...),
        shown by ``mspp info``.
    """

    data: np.ndarray
    spacing: Vec3 = (1.0, 1.0, 1.0)
    window: tuple[float, float] | str | None = None
    name: str = "volume"
    meta: dict[str, str] = field(default_factory=dict)
    _range: tuple[float, float] | None = field(default=None, init=False, repr=False)
    _auto: tuple[float, float] | None = field(default=None, init=False, repr=False)
    _blocks: tuple | None = field(default=None, init=False, repr=False)
    """Integer data's empty-space blocks (:func:`mspp.emptyspace.block_min_max`), when they were
    computed ahead of the frame (a time series' background reader)."""

    def __post_init__(self) -> None:
        data = self.data
        from .lazy import is_lazy

        if not isinstance(data, np.ndarray) and not is_lazy(data):
            data = np.asarray(data)
        if data.dtype == np.bool_:
            data = data.view(np.uint8)  # a mask: 0 / 1, no copy
        if data.ndim != 3:
            raise InputError(f"volume data must be 3-D [z][y][x], got shape {data.shape}")
        if min(data.shape) < 1:
            raise InputError(f"volume has an empty axis: shape {data.shape}")
        if data.dtype.kind not in "uif":
            raise InputError(f"volume dtype {data.dtype} is not a real number type")
        self.data = data
        sp = check_vec3(self.spacing, "spacing")
        if not all(x > 0 for x in sp):
            raise InputError(f"spacing must be positive, got {self.spacing!r}")
        self.spacing = sp
        if self.window is not None:
            self.window = self._resolve_window(self.window)

    def _resolve_window(self, spec) -> tuple[float, float] | None:
        """``(lo, hi)`` for a window spec: numbers, ``auto`` (None: computed when needed),
        ``full`` or a preset name (:func:`mspp.windows.resolve_window`)."""
        if isinstance(spec, str):
            if spec == "auto":
                return None
            from .windows import resolve_window

            return resolve_window(spec, self)
        return self._check_window(spec)

    @staticmethod
    def _check_window(window: Sequence[float]) -> tuple[float, float]:
        try:
            lo, hi = (float(x) for x in window)
        except (TypeError, ValueError):
            raise InputError(f"window must be two numbers LO,HI, got {window!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise InputError(f"window needs finite LO < HI, got {lo:g},{hi:g}")
        return lo, hi

    @property
    def dims(self) -> tuple[int, int, int]:
        """Voxel counts ``(nx, ny, nz)``."""
        nz, ny, nx = self.data.shape
        return nx, ny, nz

    @property
    def extents(self) -> np.ndarray:
        """Box size in world units ``(ex, ey, ez)``: dims * spacing scaled so the largest is 1."""
        sp = np.asarray(self.spacing)
        size = np.asarray(self.dims, dtype=np.float64) * (sp / sp.max())  # no overflow
        return size / size.max()

    @property
    def reference_step(self) -> float:
        """The step ``d0`` that transfer-function opacities are defined for: 1 / max(dims)."""
        return 1.0 / max(self.dims)

    @property
    def value_range(self) -> tuple[float, float]:
        """Finite min and max of the data (computed once, a slab at a time); ``(0, 1)`` when
        no value is finite (:attr:`has_finite_values`)."""
        if self._range is None:
            self._range = finite_range(self.data)
        lo, hi = self._range
        return (0.0, 1.0) if math.isnan(lo) else (lo, hi)

    @property
    def has_finite_values(self) -> bool:
        """False when every voxel is NaN or Inf (nothing can be drawn)."""
        self.value_range  # noqa: B018 - computes the range once
        return not math.isnan(self._range[0])

    @property
    def full_window(self) -> tuple[float, float]:
        """The value range as a window (a constant volume's widened to ``v .. v + 1``, wider
        for ``|v| > 1024``: :func:`constant_width`; its value then sits at ``s = 0``:
        :meth:`suggested_window` and :func:`mspp.windows.choose_window` put it where it
        shows)."""
        lo, hi = self.value_range
        if not hi > lo:
            return lo, lo + constant_width(lo)
        return lo, hi

    @property
    def effective_window(self) -> tuple[float, float]:
        """The window in use: the explicit one, or the ``auto`` window
        (:meth:`suggested_window`)."""
        if self.window is not None:
            return self.window
        return self.suggested_window()

    def suggested_window(self) -> tuple[float, float]:
        """The ``auto`` window (computed once). For CT in Hounsfield units
        (:meth:`looks_like_hu`) the ``ct-bone`` preset's window, which shows bone and contrast;
        otherwise one that leaves out the background, from the end of the histogram's tallest
        peak (the first valley after it, or where it falls to 1 % of its height) to the max.

        Falls back to the value range when the data has no such structure; a constant volume
        gets ``v - 1 .. v`` (:func:`constant_width`), which puts its value at ``s = 1``, where
        transfer functions are opaque.
        """
        if self._auto is None:
            self._auto = self._suggest()
        return self._auto

    def _sample(self) -> np.ndarray:
        """A few million of the finite voxels (every k-th along each axis)."""
        data = self.data
        step = max(1, round((data.size / 4e6) ** (1 / 3)))
        # float64: histograms of float16 or float32 data near their type's edge do not overflow
        sample = np.asarray(data[::step, ::step, ::step], dtype=np.float64)
        if data.dtype.kind == "f":
            sample = sample[np.isfinite(sample)]
        return sample

    def looks_like_hu(self) -> bool:
        """Whether the data look like CT in Hounsfield units: of a signed type (signed integers
        or floats), reaching above 0, and with air where HU put it, either

        - a peak near -1000: at least 5 % of the voxels within -1100..-900 (air outside the
          body and in the airways; padding at -1024 counts too), or
        - clipped below at a floor in -1024..0 holding at least 25 % of the voxels (air and
          fat clipped, as in some published CT volumes), the voxels above it peaking in soft
          tissue (-100..100 HU, 25-HU bins) and the data reaching bone (1000 or more).

        Unsigned data (an offset CT such as ``headsq``, uint8 scans, MRI magnitudes) never
        match, nor do signed data with a background of zeros beside tissue of other values.
        """
        lo, hi = self.value_range
        if self.data.dtype.kind not in "if" or not hi > 0:
            return False
        sample = self._sample()
        if sample.size == 0:
            return False
        if lo <= -900:
            air = np.count_nonzero((sample >= -1100) & (sample <= -900))
            if air >= 0.05 * sample.size:
                return True
        if not (-1024 <= lo <= 0 and hi >= 1000):
            return False
        if np.count_nonzero(sample == lo) < 0.25 * sample.size:
            return False
        above = sample[sample > lo]
        if above.size == 0:
            return False
        edges = np.arange(lo, min(hi, 3100.0) + 25.0, 25.0)
        counts, edges = np.histogram(above, bins=edges)
        mode = float(edges[int(np.argmax(counts))])
        return -100.0 <= mode <= 100.0

    def _suggest(self) -> tuple[float, float]:
        lo, hi = self.value_range
        if not hi > lo:
            return lo - constant_width(lo), lo
        if self.looks_like_hu():
            from .windows import WINDOW_PRESETS

            level, width = WINDOW_PRESETS["ct-bone"].level_width
            return level - width / 2, level + width / 2
        sample = self._sample()
        if sample.size == 0:
            return lo, hi
        bins = 128
        h, edges = value_histogram(sample, lo, hi, bins)
        h = np.convolve(h, np.ones(5) / 5, mode="same")
        peak = int(np.argmax(h))
        i = peak
        while i + 1 < bins and h[i + 1] <= h[i] and h[i + 1] > 0.01 * h[peak]:
            i += 1
        start = float(edges[i + 1])
        if not start < hi or (sample >= start).mean() < 1e-4:
            return lo, hi
        return start, hi

    def with_window(self, window: Sequence[float] | str | None) -> Volume:
        """A copy sharing the data (and what was computed from it: value range, auto window)
        with another value window (as the ``window`` parameter takes it; None: ``auto``)."""
        out = replace(self, window=None)
        out._range, out._auto, out._blocks = self._range, self._auto, self._blocks
        if window is not None:
            out.window = out._resolve_window(window)
        return out

    def normalized(self) -> np.ndarray:
        """The data mapped through the window onto ``s`` in [0, 1] (float32), NaN as 0."""
        lo, hi = self.effective_window
        s = (np.asarray(self.data, dtype=np.float32) - np.float32(lo)) / np.float32(hi - lo)
        return np.nan_to_num(np.clip(s, 0.0, 1.0), nan=0.0)


# --------------------------------------------------------------------------------------------
# Transfer function
# --------------------------------------------------------------------------------------------

LUT_SIZE = 256


@functools.lru_cache(maxsize=64)
def _lut(color: tuple, opacity: tuple, size: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, size)
    c = np.asarray(color)
    o = np.asarray(opacity)
    rgb = np.stack([np.interp(s, c[:, 0], c[:, k]) for k in (1, 2, 3)], axis=1)
    alpha = np.interp(s, o[:, 0], o[:, 1])
    return np.concatenate([srgb_to_linear(rgb), alpha[:, None]], axis=1).astype(np.float32)


@dataclass(frozen=True)
class TransferFunction:
    """A 1-D transfer function: piecewise-linear colour and opacity over ``s`` in [0, 1].

    Parameters
    ----------
    color : sequence of (s, r, g, b)
        Colour control points, sRGB in [0, 1], ``s`` increasing.
    opacity : sequence of (s, a)
        Opacity control points; ``a`` is the opacity of one reference step (one voxel of the
        largest dimension, ALGORITHMS.md §1) and is opacity-corrected for the actual step.
    name : str
        A label (the preset name).
    data_range : tuple of float, optional
        The data values that ``s = 0`` and ``s = 1`` stand for, when the function was made for
        absolute values (an imported ParaView colour map). The CLI uses it as the value window
        unless ``--window`` is given; the renderer itself always uses the volume's window.
    """

    color: tuple[tuple[float, float, float, float], ...]
    opacity: tuple[tuple[float, float], ...]
    name: str = "custom"
    data_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        color = tuple(tuple(float(x) for x in p) for p in self.color)
        opacity = tuple(tuple(float(x) for x in p) for p in self.opacity)
        if not color or any(len(p) != 4 for p in color):
            raise InputError("transfer function colour points must be (s, r, g, b)")
        if not opacity or any(len(p) != 2 for p in opacity):
            raise InputError("transfer function opacity points must be (s, a)")
        for kind, pts in (("colour", color), ("opacity", opacity)):
            s = [p[0] for p in pts]
            if any(b < a for a, b in itertools.pairwise(s)):
                raise InputError(f"transfer function {kind} points must have increasing s")
            if not all(0.0 <= v <= 1.0 for p in pts for v in p):
                raise InputError(f"transfer function {kind} values must lie in [0, 1]")
        object.__setattr__(self, "color", color)
        object.__setattr__(self, "opacity", opacity)
        if self.data_range is not None:
            object.__setattr__(self, "data_range", Volume._check_window(self.data_range))

    def lut(self, size: int = LUT_SIZE) -> np.ndarray:
        """The lookup table: ``(size, 4)`` float32, linear RGB and reference opacity ``alpha0``.

        Entry ``i`` holds the function at ``s = i / (size - 1)``.
        """
        return _lut(self.color, self.opacity, size).copy()

    @property
    def is_empty(self) -> bool:
        """True when every opacity is zero (nothing is drawn)."""
        return all(a == 0.0 for _, a in self.opacity)

    @classmethod
    def preset(cls, name: str) -> TransferFunction:
        """A named preset (:data:`PRESETS`) or a matplotlib colour-map name (``viridis``,
        ``gray``, ``magma``...: its colours with a linear opacity ramp, :mod:`mspp.colormaps`)."""
        if name in PRESETS:
            return PRESETS[name]()
        from . import colormaps

        found = colormaps.points(name) if isinstance(name, str) else None
        if found is None:
            raise InputError(
                f"unknown transfer function preset {name!r}; choose one of {', '.join(PRESETS)}"
                f" {colormaps.unknown_hint()}"
            )
        color, opacity = found
        return cls(color=color, opacity=opacity, name=name)


def _grayscale() -> TransferFunction:
    return TransferFunction(
        color=((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0)),
        opacity=((0.0, 0.0), (0.1, 0.0), (1.0, 0.35)),
        name="grayscale",
    )


def _ct_bone() -> TransferFunction:
    return TransferFunction(
        color=(
            (0.0, 0.55, 0.25, 0.15),
            (0.35, 0.9, 0.6, 0.45),
            (0.6, 1.0, 0.95, 0.85),
            (1.0, 1.0, 1.0, 1.0),
        ),
        opacity=((0.0, 0.0), (0.3, 0.0), (0.42, 0.35), (1.0, 0.9)),
        name="ct-bone",
    )


def _ct_soft() -> TransferFunction:
    return TransferFunction(
        color=(
            (0.0, 0.6, 0.2, 0.15),
            (0.2, 0.85, 0.45, 0.35),
            (0.35, 0.95, 0.75, 0.6),
            (1.0, 1.0, 1.0, 0.95),
        ),
        opacity=((0.0, 0.0), (0.12, 0.0), (0.2, 0.04), (0.3, 0.06), (0.42, 0.5), (1.0, 0.8)),
        name="ct-soft",
    )


def _engine() -> TransferFunction:
    # Engine (uint8): air below ~90, the block's metal at 120..170, dense parts above 220.
    return TransferFunction(
        color=(
            (0.0, 0.35, 0.45, 0.6),
            (0.45, 0.55, 0.65, 0.8),
            (0.65, 0.8, 0.82, 0.85),
            (0.85, 0.95, 0.6, 0.3),
            (1.0, 1.0, 0.9, 0.7),
        ),
        opacity=((0.0, 0.0), (0.36, 0.0), (0.47, 0.02), (0.62, 0.05), (0.8, 0.3), (1.0, 0.9)),
        name="engine",
    )


PRESETS: dict[str, Callable[[], TransferFunction]] = {
    "grayscale": _grayscale,
    "ct-bone": _ct_bone,
    "ct-soft": _ct_soft,
    "engine": _engine,
}
"""Transfer-function presets by name; :meth:`TransferFunction.preset` builds one."""


# --------------------------------------------------------------------------------------------
# Camera and light
# --------------------------------------------------------------------------------------------


# For each "up" axis: the world directions of the canonical right, up and back (eye) axes.
_UP_FRAMES = {
    "+y": np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]),
    "-y": np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, 1]]),
    "+z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "-z": np.array([[-1.0, 0, 0], [0, 0, -1], [0, -1, 0]]),
    "+x": np.array([[0.0, 0, -1], [1, 0, 0], [0, -1, 0]]),
    "-x": np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]),
}


@functools.lru_cache(maxsize=256)
def _orbit_basis(azimuth: float, elevation: float, up: str) -> np.ndarray:
    az, el = math.radians(azimuth), math.radians(elevation)
    sa, ca, se, ce = math.sin(az), math.cos(az), math.sin(el), math.cos(el)
    back = (sa * ce, se, ca * ce)
    right = (ca, 0.0, -sa)
    up_axis = (  # back x right
        back[1] * right[2] - back[2] * right[1],
        back[2] * right[0] - back[0] * right[2],
        back[0] * right[1] - back[1] * right[0],
    )
    # Orbit in a canonical frame (right x, up y, back z), then turn it onto the chosen axes.
    b = np.array([right, up_axis, back]) @ _UP_FRAMES[up]
    b.flags.writeable = False
    return b


@dataclass(frozen=True)
class Camera:
    """An orbit camera around ``target``.

    Parameters
    ----------
    azimuth, elevation : float
        Degrees. ``(0, 0)`` looks along -z with +y up; azimuth turns about +y, elevation lifts
        the eye towards +y.
    distance : float, optional
        Eye distance from the target; default fits the box's bounding sphere in the view.
    fov : float
        Vertical field of view in degrees (for orthographic, it sets the view height together
        with ``distance``: half-height = distance * tan(fov / 2)).
    projection : {"perspective", "orthographic"}
    target : tuple of float
        The point orbited (pan moves it).
    up : {"+y", "-y", "+z", "-z", "+x", "-x"}
        The world axis shown upwards, about which azimuth turns. ``+z`` suits medical volumes
        (superior up); there ``(0, 0)`` looks from -y (anterior in LPS) towards +y.
    """

    azimuth: float = setting(30.0, label="camera azimuth", flag="--azimuth", metavar="DEG")
    elevation: float = setting(20.0, label="camera elevation", flag="--elevation", metavar="DEG")
    distance: float | None = setting(
        None,
        kind="float",
        positive=True,
        label="camera distance",
        flag="--distance",
        help="eye distance (default: fit)",
    )
    fov: float = setting(
        30.0, lo=1.0, hi=150.0, unit="degrees", label="camera fov", flag="--fov", metavar="DEG"
    )
    projection: Literal["perspective", "orthographic"] = setting(
        "perspective",
        label="camera projection",
        flag="--orthographic",
        flag_value="orthographic",
        help="orthographic projection",
    )
    target: Vec3 = setting((0.0, 0.0, 0.0), label="camera target")
    up: str = setting(
        "+y",
        choices=tuple(_UP_FRAMES),
        label="camera up",
        flag="--up",
        help="world axis shown upwards (default {default}; the demo uses -z, as VTK does for"
        " headsq)",
    )

    def __post_init__(self) -> None:
        validate(self)

    def basis(self) -> np.ndarray:
        """Rows: camera right, up and backward (eye direction from the target) in world space
        (read-only; computed once per orientation)."""
        return _orbit_basis(self.azimuth, self.elevation, self.up)

    def resolved_distance(self, extents: np.ndarray) -> float:
        """The eye distance: explicit, or fitting the box's bounding sphere into the view."""
        if self.distance is not None:
            return float(self.distance)
        radius = 0.5 * float(np.linalg.norm(extents))
        return 1.04 * radius / math.sin(math.radians(self.fov) / 2)

    def eye(self, extents: np.ndarray) -> np.ndarray:
        """Eye position in world space."""
        return np.asarray(self.target) + self.basis()[2] * self.resolved_distance(extents)

    def view_direction(self) -> np.ndarray:
        """Unit ``wv``: from the eye into the scene along the central ray."""
        return -self.basis()[2]

    def view_matrix(self, extents: np.ndarray) -> np.ndarray:
        """World -> eye (4x4, column vectors)."""
        b = self.basis()
        m = np.eye(4)
        m[:3, :3] = b
        m[:3, 3] = -b @ self.eye(extents)
        return m

    def projection_matrix(
        self, extents: np.ndarray, aspect: float, depth_radius: float | None = None
    ) -> np.ndarray:
        """Eye -> clip (4x4, OpenGL conventions) with near/far planes around the box, or
        around the sphere of ``depth_radius`` about the origin (a scene with surfaces beyond
        the box); the field of view does not depend on it."""
        dist = self.resolved_distance(extents)
        radius = 0.5 * float(np.linalg.norm(extents)) if depth_radius is None else depth_radius
        radius += 1e-3
        offset = float(np.linalg.norm(np.asarray(self.target)))
        t = math.tan(math.radians(self.fov) / 2)
        far = dist + offset + radius
        if self.projection == "orthographic":
            near = dist - offset - radius
            top = dist * t
            right = top * aspect
            return np.array(
                [
                    [1 / right, 0, 0, 0],
                    [0, 1 / top, 0, 0],
                    [0, 0, -2 / (far - near), -(far + near) / (far - near)],
                    [0, 0, 0, 1],
                ]
            )
        near = max(dist - offset - radius, far * 1e-3)
        return np.array(
            [
                [1 / (t * aspect), 0, 0, 0],
                [0, 1 / t, 0, 0],
                [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                [0, 0, -1, 0],
            ]
        )


# What both kinds of light have, declared once (the keywords of their setting()).
_LIGHT_COLOR = dict(
    default=(1.0, 1.0, 1.0),
    kind="colour",
    label="light colour",
    key="light_color",
    flag="--light-color",
    metavar="R,G,B",
    help="light colour, 0..1 or 0..255 (default white)",
)
_AMBIENT = dict(
    default=0.2,
    lo=0.0,
    hi=1.0,
    label="light ambient",
    key="ambient",
    flag="--ambient",
    help="unshadowed light fraction {lo}..{hi} (default {default})",
)
_LIGHT_SPACE = dict(
    default="view",
    label="light space",
    key="light_space",
    flag="--light-space",
    help="frame of --light-dir / --light-pos (default {default}: the light turns with the camera)",
)


@dataclass(frozen=True)
class DirectionalLight:
    """A directional light (ALGORITHMS.md §1-2).

    Parameters
    ----------
    direction : tuple of float
        The direction in which the light travels (from the light into the scene).
    color : tuple of float
        sRGB colour ``Lc`` in [0, 1].
    ambient : float
        Fraction ``ka`` in [0, 1] of light that reaches every sample unshadowed.
    space : {"view", "world"}
        ``view``: ``direction`` is in camera coordinates (x right, y up, z towards the viewer),
        so the light turns with the camera; ``world``: fixed in the volume's frame.
    """

    direction: Vec3 = setting(
        (1.0, -1.0, -1.0),
        nonzero=True,
        label="light direction",
        key="light_direction",
        flag="--light-dir",
        metavar="X,Y,Z",
        help="direction the light travels, in camera space (x right, y up, z towards the viewer;"
        " default {default}: from the upper left front)",
    )
    color: Vec3 = setting(**_LIGHT_COLOR)
    ambient: float = setting(**_AMBIENT)
    space: Literal["view", "world"] = setting(**_LIGHT_SPACE)

    def __post_init__(self) -> None:
        validate(self)

    def world_direction(self, camera: Camera) -> np.ndarray:
        """Unit ``wl`` in world space."""
        d = np.asarray(self.direction, dtype=np.float64)
        d = d / np.abs(d).max()  # first to magnitude 1: a direction of 1e300 cannot overflow
        if self.space == "view":
            d = camera.basis().T @ d
        return d / np.linalg.norm(d)


MAX_LIGHT_DISTANCE = 1e6
"""A point light farther than this (box sizes, per coordinate) is a directional light to
within float32 precision; the GPU's light projection would overflow long before 1e300."""


@dataclass(frozen=True)
class PointLight:
    """A point light (ALGORITHMS.md §1: the direction from the light replaces ``wl``).

    Light leaves ``position`` in every direction; the renderer slices the box along the
    half-angle between the view and the direction from the light to the box centre (falling
    back towards that direction where some box point would be lit against the slice order)
    and uses a perspective light projection from ``position`` covering the box. The light must
    lie outside the box's bounding sphere.

    Parameters
    ----------
    position : tuple of float
        Where the light is.
    color : tuple of float
        sRGB colour ``Lc`` in [0, 1].
    ambient : float
        Fraction ``ka`` in [0, 1] of light that reaches every sample unshadowed.
    space : {"view", "world"}
        ``view``: ``position`` is in camera coordinates (x right, y up, z towards the viewer)
        about the camera's target, so the light moves with the camera; ``world``: a point in the
        volume's frame (the box is centred at the origin, its largest side 1).
    """

    position: Vec3 = setting(
        (1.0, 1.0, 1.0),
        label="light position",
        key="light_position",
        flag="--light-pos",
        metavar="X,Y,Z",
        help="a point light at this position instead of --light-dir's directional light, in the"
        " frame of --light-space (view: camera axes about the orbit centre; world: the volume's"
        " box, centred at 0 with largest side 1); it must lie outside the box's bounding sphere",
    )
    color: Vec3 = setting(**_LIGHT_COLOR)
    ambient: float = setting(**_AMBIENT)
    space: Literal["view", "world"] = setting(**_LIGHT_SPACE)

    def __post_init__(self) -> None:
        validate(self)
        if max(abs(x) for x in self.position) > MAX_LIGHT_DISTANCE:
            raise InputError(
                f"light position {','.join(f'{x:g}' for x in self.position)} lies more than"
                f" {MAX_LIGHT_DISTANCE:g} from the volume: so far away it is a directional"
                " light (--light-dir, DirectionalLight)"
            )

    def world_position(self, camera: Camera) -> np.ndarray:
        """The light's position in world space."""
        p = np.asarray(self.position, dtype=np.float64)
        if self.space == "view":
            p = np.asarray(camera.target) + camera.basis().T @ p
        return p

    def world_direction(self, camera: Camera) -> np.ndarray:
        """Unit direction from the light to the box centre (the origin): the ``wl`` of the
        light's central ray. Raises :class:`InputError` for a light at the centre."""
        d = -self.world_position(camera)
        n = float(np.linalg.norm(d))
        if n < 1e-9:
            raise InputError("point light must not sit at the centre of the volume")
        return d / n


Light = DirectionalLight | PointLight
"""Either kind of light a scene may have."""


@dataclass(frozen=True)
class Illumination:
    """How light interacts with the medium beyond the hard shadow (ALGORITHMS.md §6).

    Parameters
    ----------
    translucency : float
        Forward-scattering spread in [0, 1]: the light buffer is blurred from slice to slice
        (half-angle) or group to group (MSPP, fused MSPP) with a disk whose spread is set in
        world units along the light path (:func:`mspp.planner.penumbra_width`), whatever the
        slice count and the light buffer's resolution: at 1 an opaque occluder's penumbra on a
        receiver at distance ``D`` is at least ``0.25 D`` wide (a 14-degree cone's). 0 gives
        hard shadows.
    shadow_tint : tuple of float
        The medium's transmitted colour (sRGB-free, linear weights in [0, 1]): a sample
        attenuates channel c by ``(1 - alpha)^(2 - tint_c)``; white gives grey shadows.
    shading : {"none", "phong"}
        Local shading: ``phong`` is gradient-based Blinn-Phong times the volume shadow.
    diffuse, specular, shininess : float
        Blinn-Phong coefficients (with the light's ambient fraction).
    """

    translucency: float = setting(
        0.0,
        lo=0.0,
        hi=1.0,
        flag="--translucency",
        metavar="F",
        help="soft shadows / forward scattering, 0 (hard) .. 1 (default {default})",
    )
    shadow_tint: Vec3 = setting(
        (1.0, 1.0, 1.0),
        kind="colour",
        label="shadow tint",
        flag="--shadow-tint",
        metavar="R,G,B",
        help="the medium's transmitted colour: shadows take it (default white: grey shadows)",
    )
    shading: Literal["none", "phong"] = setting(
        "none",
        flag="--shading",
        help="local shading: gradient Blinn-Phong times the volume shadow (default {default})",
    )
    diffuse: float = setting(1.0, lo=0.0, hi=4.0, flag="--diffuse", help="Phong diffuse weight")
    specular: float = setting(0.3, lo=0.0, hi=4.0, flag="--specular", help="Phong specular weight")
    shininess: float = setting(24.0, lo=0.0, hi=1024.0, flag="--shininess", help="Phong exponent")

    def __post_init__(self) -> None:
        validate(self)


# --------------------------------------------------------------------------------------------
# Render settings
# --------------------------------------------------------------------------------------------


LIGHT_SIZE_AUTO = (128, 1024)
"""The range of the ``"auto"`` light buffer resolution (the image's larger side)."""

MAX_SLICES_PER_PASS = 64
"""The largest slices per pass any method takes (fused MSPP's light layers, MSPP unshadowed)."""

MAX_CLIP_PLANES = 6
"""The most clip planes a frame takes (:attr:`RenderSettings.clip_planes`)."""

FULL_BOX = (0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
""":attr:`RenderSettings.crop` that keeps the whole box."""

Plane = tuple[float, float, float, float]


def _method_names() -> tuple[str, ...]:
    """The names in the method registry, asked when needed: its modules import this one."""
    from .methods import METHODS

    return tuple(METHODS)


@dataclass(frozen=True)
class RenderSettings:
    """How to render: method and its parameters, shared by `render`, `Renderer` and the CLI.

    Parameters
    ----------
    method : str
        A name in :data:`mspp.methods.METHODS` (``view-aligned``, ``half-angle``, ``mspp``,
        ``mspp-fused``: the default, the fastest shadowed method).
    slices : int or "auto"
        Number of slices ``N`` across the box; ``"auto"`` (the default): about one slice per
        voxel crossed along the slicing direction, times ``quality``
        (:func:`mspp.planner.auto_slices`).
    quality : float
        Scales the ``"auto"`` slice count (2: twice the slices; ignored for a given count).
    slices_per_pass : int or "auto"
        ``n`` for the multi-slice methods (``mspp``: up to the GPU's colour attachments with
        shadows, :data:`MAX_SLICES_PER_PASS` without, where no light targets are written);
        ``"auto"`` (the default): the method's own
        (:attr:`~mspp.methods.base.Method.default_slices_per_pass`: 16 for ``mspp-fused``, 4
        for ``mspp``).
    shadows : bool
        Volume shadows on or off (methods without shadows ignore it).
    light_volume : bool
        With shadows: every method that composites eye samples (view-aligned, half-angle,
        mspp, mspp-fused) reads the transmittance from a 3-D light volume (trilinear) that
        fused MSPP light passes build along the light (:mod:`mspp.lightvolume`); it is rebuilt
        only when its key (light, transfer function, window, clipping, volume, resolution,
        precision, translucency) changes, so camera moves cost eye passes only.
    light_volume_divisor : int
        The light volume's resolution: the volume's voxels per axis over this (grown until
        the light volume fits half of ``max_volume_mib``).
    light_size : int or "auto"
        Light and attenuation buffer resolution ``R`` (``R x R``); ``"auto"`` (the default):
        the image's larger side within [128, 1024] (:meth:`light_size_for`).
    precision : {"float32", "float16"}
        Eye, light and attenuation buffer format. float16 halves memory and bandwidth but
        moves a 512-slice shadowed image by several 1/255 (docs/precision).
    background : tuple of float
        sRGB background colour.
    transparent : bool
        Leave the background out: the image's alpha is the volume's accumulated opacity (1
        where an opaque mesh or the ground is) and its colour is straight (not premultiplied)
        sRGB, so that the image composited over the background colour (in linear light) is
        the opaque image; where nothing is drawn the pixel is the background colour with alpha
        0. For figures composited over other content (PNG, TIFF).
    early_termination : float
        Fused MSPP: a front-to-back eye ray stops once its opacity reaches this, and a light
        ray once its transmittance falls to ``1 - early_termination`` (1 disables both). Each
        changes a pixel by at most ``1 - early_termination`` of full scale.
    skip_empty : bool
        Fused MSPP: skip samples in blocks where the transfer function is zero (exact).
    preintegrate : bool
        Classify the slab between a sample and the next slice along its ray by the
        pre-integration table (ALGORITHMS.md §8; :mod:`mspp.preintegration`), eye and light
        samples alike, in every slice method; False point-samples the transfer function.
    crop : tuple of float
        The part of the box kept, ``(x0, x1, y0, y1, z0, z1)`` as fractions of the box along
        the data's x, y and z axes (``0 <= lo < hi <= 1``; default the whole box). The slices
        span the cropped box, so a crop renders as the cropped sub-volume would.
    clip_planes : tuple of (nx, ny, nz, d)
        Up to :data:`MAX_CLIP_PLANES` planes, in the volume's frame (the box centred at the
        origin, its largest side 1, x, y, z the data's axes): a point ``p`` is kept where
        ``nx px + ny py + nz pz + d >= 0`` for every plane (the side the normal points to;
        with a unit normal, ``-d`` is the plane's signed distance from the box centre).
        What is cropped or clipped away is neither seen nor casts a shadow; opaque meshes and
        the ground are not clipped.
    brick_size : int or "auto"
        Upload the volume as bricks of at most this many voxels a side (ALGORITHMS.md §9,
        :mod:`mspp.bricks`); ``"auto"`` bricks a volume only when it is beyond the driver's
        3-D texture size. A bricked image equals the unbricked one; bricks the transfer
        function makes empty are neither drawn nor uploaded.
    max_volume_mib : int
        GPU memory budget for the volume texture; a larger volume is downsampled, with a
        :class:`~mspp.errors.MsppWarning`.
    """

    method: str = setting(
        "mspp-fused",
        choices=_method_names,
        flag="--method",
        help="rendering method (default {default}; mspp is the paper's algorithm)",
    )
    slices: int | Literal["auto"] = setting(
        "auto",
        kind="int",
        auto=True,
        lo=1,
        hi=8192,
        ui=(16, 1024),
        flag="--slices",
        metavar="N|auto",
        help="number of slices; auto: about one per voxel crossed along the slicing direction,"
        " times --quality (default {default})",
    )
    quality: float = setting(
        1.0,
        lo=0.05,
        hi=16.0,
        ui=(0.25, 4.0),
        flag="--quality",
        metavar="Q",
        help="scales the auto slice count, {lo}..{hi} (default {default})",
    )
    slices_per_pass: int | Literal["auto"] = setting(
        "auto",
        kind="int",
        auto=True,
        lo=1,
        hi=MAX_SLICES_PER_PASS,
        ui=(1, MAX_SLICES_PER_PASS),
        flag="--slices-per-pass",
        metavar="n|auto",
        help="slices per pass of mspp (1..8 with shadows: one colour attachment per slice, up to"
        " {hi} without) and mspp-fused (up to {hi}); auto: the method's own, 16 for mspp-fused,"
        " 4 for mspp (default {default})",
    )
    shadows: bool = setting(True, flag="--no-shadows", help="turn volume shadows off")
    light_volume: bool = setting(
        False,
        label="light volume",
        flag="--light-volume",
        help="read the shadow from a 3-D light volume built by MSPP light passes along the"
        " light, rebuilt only when the light, the transfer function, the window, the clipping"
        " or the volume changes (camera moves reuse it)",
    )
    light_volume_divisor: int = setting(
        2,
        lo=1,
        hi=16,
        label="light volume divisor",
        flag="--light-volume-divisor",
        metavar="D",
        help="the light volume's resolution: the volume's voxels per axis over D, {lo}..{hi}"
        " (default {default}; grown until it fits half the --max-memory budget)",
    )
    light_size: int | Literal["auto"] = setting(
        "auto",
        kind="int",
        auto=True,
        lo=8,
        hi=8192,
        flag="--light-size",
        metavar="R|auto",
        help="light buffer resolution R x R; auto: the image's larger side within"
        f" [{LIGHT_SIZE_AUTO[0]}, {LIGHT_SIZE_AUTO[1]}] (default {{default}})",
    )
    precision: Literal["float32", "float16"] = setting(
        "float32", flag="--precision", help="eye/light buffer format (default {default})"
    )
    background: Vec3 = setting(
        (0.1, 0.1, 0.1),
        kind="colour",
        flag="--background",
        metavar="R,G,B",
        help="background colour, 0..1 or 0..255",
    )
    transparent: bool = setting(
        False,
        label="transparent background",
        flag="--transparent",
        help="transparent background: alpha from the volume's opacity (straight sRGB colour;"
        " PNG or TIFF), for compositing",
    )
    crop: tuple[float, ...] = setting(
        FULL_BOX,
        kind="box",
        flag="--crop",
        metavar="X0,X1,Y0,Y1,Z0,Z1",
        help="keep only this part of the box, as fractions 0..1 of the box along the data's x,"
        " y, z (default {default}: all); nothing cropped away is seen or casts a shadow",
    )
    clip_planes: tuple[Plane, ...] = setting(
        (),
        kind="planes",
        hi=MAX_CLIP_PLANES,
        label="clip planes",
        key="clip",
        flag="--clip",
        metavar="NX,NY,NZ,D",
        help="clip plane (repeat, up to {hi}): keep the points x, y, z with NX*x + NY*y + NZ*z"
        " + D >= 0, in the volume's frame (box centred at 0, largest side 1; x, y, z the data's"
        " axes); e.g. 0,0,1,0 keeps z >= 0. Nothing clipped away is seen or casts"
        " a shadow",
    )
    early_termination: float = setting(
        0.995,
        lo=0.5,
        hi=1.0,
        flag="--early-termination",
        metavar="A",
        help="mspp-fused: stop a ray at this eye opacity, {lo}..{hi}, 1 = off (default {default})",
    )
    skip_empty: bool = setting(
        True,
        flag="--no-empty-skip",
        help="mspp-fused: do not skip blocks where the transfer function is zero",
    )
    preintegrate: bool = setting(
        True,
        flag="--no-preintegration",
        help="point-sample the transfer function on each slice instead of pre-integrating"
        " it between slices",
    )
    brick_size: int | Literal["auto"] = setting(
        "auto",
        kind="int",
        auto=True,
        lo=4,
        hi=16384,
        flag="--brick-size",
        metavar="B|auto",
        help="upload the volume as bricks of at most B voxels a side; auto: only a volume"
        " beyond the GPU's 3-D texture size (default {default})",
    )
    max_volume_mib: int = setting(
        4096,
        lo=1,
        hi=2**20,
        flag="--max-memory",
        metavar="MIB",
        help="volume texture budget; larger volumes are downsampled (default {default} MiB)",
    )

    def __post_init__(self) -> None:
        validate(self)

    def light_size_for(self, size: Sequence[int]) -> int:
        """The light buffer's resolution for an image of ``size`` ``(W, H)``: ``light_size``,
        or for ``"auto"`` the larger side clamped to :data:`LIGHT_SIZE_AUTO`."""
        if self.light_size != AUTO:
            return int(self.light_size)
        lo, hi = LIGHT_SIZE_AUTO
        return int(min(max(max(int(x) for x in size), lo), hi))
