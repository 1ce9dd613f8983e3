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
from .settings import check_vec3, setting, validate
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


@dataclass(eq=False)
class Volume:
    """A scalar volume.

    Parameters
    ----------
    data : numpy.ndarray
        Three-dimensional array indexed ``[z][y][x]`` (x varies fastest).
    spacing : tuple of float
        Voxel size ``(sx, sy, sz)``, all positive. Shapes the box (ALGORITHMS.md §1).
    window : tuple of float, optional
        Value window ``(lo, hi)`` mapped onto ``s in [0, 1]``. Default: the data's min..max.
    name : str
        A label for messages and statistics (the file name when loaded).
    meta : dict of str to str
        What the reader found out (``format``, ``orientation``, ``modality``, ``rescale``...),
        shown by ``mspp info``.
    """

    data: np.ndarray
    spacing: Vec3 = (1.0, 1.0, 1.0)
    window: tuple[float, float] | None = None
    name: str = "volume"
    meta: dict[str, str] = field(default_factory=dict)
    _range: tuple[float, float] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        data = self.data
        if not isinstance(data, np.ndarray):
            data = np.asarray(data)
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
            self.window = self._check_window(self.window)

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
        size = np.asarray(self.dims, dtype=np.float64) * np.asarray(self.spacing)
        return size / size.max()

    @property
    def reference_step(self) -> float:
        """The step ``d0`` that transfer-function opacities are defined for: 1 / max(dims)."""
        return 1.0 / max(self.dims)

    @property
    def value_range(self) -> tuple[float, float]:
        """Finite min and max of the data (computed once)."""
        if self._range is None:
            finite = (
                self.data if self.data.dtype.kind in "ui" else self.data[np.isfinite(self.data)]
            )
            if finite.size == 0:
                self._range = (0.0, 1.0)
            else:
                self._range = (float(finite.min()), float(finite.max()))
        return self._range

    @property
    def effective_window(self) -> tuple[float, float]:
        """The window in use: the explicit one, or the value range (widened if constant)."""
        if self.window is not None:
            return self.window
        lo, hi = self.value_range
        if not hi > lo:
            hi = lo + 1.0
        return lo, hi

    def suggested_window(self) -> tuple[float, float]:
        """A window that leaves out the background: from the end of the histogram's tallest
        peak (the first valley after it, or where it falls to 1 % of its height) to the max.

        Falls back to the value range when the data has no such structure.
        """
        lo, hi = self.value_range
        if not hi > lo:
            return lo, lo + 1.0
        data = self.data
        step = max(1, round((data.size / 4e6) ** (1 / 3)))  # a few million voxels are plenty
        sample = data[::step, ::step, ::step]
        if sample.dtype.kind == "f":
            sample = sample[np.isfinite(sample)]
        bins = 128
        h, edges = np.histogram(sample, bins=bins, range=(lo, hi))
        h = np.convolve(h, np.ones(5) / 5, mode="same")
        peak = int(np.argmax(h))
        i = peak
        while i + 1 < bins and h[i + 1] <= h[i] and h[i + 1] > 0.01 * h[peak]:
            i += 1
        start = float(edges[i + 1])
        if not start < hi or (sample >= start).mean() < 1e-4:
            return lo, hi
        return start, hi

    def with_window(self, window: Sequence[float] | None) -> Volume:
        """A copy sharing the data (and its computed value range) with another value window."""
        out = replace(self, window=None if window is None else self._check_window(window))
        out._range = self._range
        return out

    def normalized(self) -> np.ndarray:
        """The data mapped through the window onto ``s`` in [0, 1] (float32), NaN as 0."""
        lo, hi = self.effective_window
        s = (self.data.astype(np.float32) - np.float32(lo)) / np.float32(hi - lo)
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
        """A named preset; see :data:`PRESETS` for the names."""
        try:
            return PRESETS[name]()
        except KeyError:
            raise InputError(
                f"unknown transfer function preset {name!r}; choose one of {', '.join(PRESETS)}"
            ) from None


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
        if self.space == "view":
            d = camera.basis().T @ d
        return d / np.linalg.norm(d)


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
        (half-angle) or group to group (MSPP) with a disk whose radius is ``translucency``
        times the light-path step per slice. 0 gives hard shadows.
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
        A name in :data:`mspp.methods.METHODS` (``view-aligned``, ``half-angle``, ``mspp``).
    slices : int
        Number of slices ``N`` across the box.
    slices_per_pass : int
        ``n`` for the multi-slice methods (``mspp``: up to the GPU's colour attachments with
        shadows, :data:`MAX_SLICES_PER_PASS` without, where no light targets are written).
    shadows : bool
        Volume shadows on or off (methods without shadows ignore it).
    light_size : int
        Light and attenuation buffer resolution ``R`` (``R x R``).
    precision : {"float32", "float16"}
        Eye, light and attenuation buffer format. float16 halves memory and bandwidth but
        moves a 512-slice shadowed image by several 1/255 (docs/precision).
    background : tuple of float
        sRGB background colour.
    early_termination : float
        Fused MSPP: a front-to-back eye ray stops once its opacity reaches this, and a light
        ray once its transmittance falls to ``1 - early_termination`` (1 disables both). Each
        changes a pixel by at most ``1 - early_termination`` of full scale.
    skip_empty : bool
        Fused MSPP: skip samples in blocks where the transfer function is zero (exact).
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
    max_volume_mib : int
        GPU memory budget for the volume texture; a larger volume (or one beyond the driver's
        3-D texture size) is downsampled, with a :class:`~mspp.errors.MsppWarning`.
    """

    method: str = setting(
        "mspp",
        choices=_method_names,
        flag="--method",
        help="rendering method (default {default})",
    )
    slices: int = setting(
        256,
        lo=1,
        hi=8192,
        ui=(16, 1024),
        flag="--slices",
        metavar="N",
        help="number of slices (default {default})",
    )
    slices_per_pass: int = setting(
        4,
        lo=1,
        hi=MAX_SLICES_PER_PASS,
        flag="--slices-per-pass",
        metavar="n",
        help="MSPP slices per pass: 1..8 with shadows (one colour attachment per slice), up to"
        " {hi} without (default {default})",
    )
    shadows: bool = setting(True, flag="--no-shadows", help="turn volume shadows off")
    light_size: int = setting(
        512,
        lo=8,
        hi=8192,
        flag="--light-size",
        metavar="R",
        help="light buffer resolution R x R (default {default})",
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
