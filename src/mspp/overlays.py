"""Overlays drawn over a rendered image: a colour bar, a scale bar and an orientation marker.

GL-free (NumPy and Pillow), so that ``mspp render``, the window viewer, the notebook widget and
anything else that holds an RGBA frame share them. The work is split in two:

- the geometry, pure arithmetic a test can check against the camera (:func:`scale_bar`,
  :func:`axes_marker`, :func:`colorbar`): where each element goes in an image of a given size;
- :func:`layer`, which draws those elements into a straight-alpha RGBA layer of the image's
  size, and :func:`compose`, which puts a layer over an image (Porter-Duff *over* on the sRGB
  values, as a UI is drawn). :func:`draw` is the two together.

The volume image itself never contains them: a caller composes the layer when asked
(``mspp render --overlay``, :func:`mspp.render`'s ``overlays``), and the viewer draws it over
the view it shows.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .scene import Camera, TransferFunction, Volume

__all__ = [
    "OVERLAYS",
    "AxisLine",
    "ColorBar",
    "ScaleBar",
    "axes_marker",
    "colorbar",
    "compose",
    "draw",
    "layer",
    "parse_overlays",
    "patient_axes",
    "scale_bar",
]

OVERLAYS = ("colorbar", "scale", "axes")
"""The overlays by name, in the order they are drawn."""

PATIENT_LETTERS = (("L", "R"), ("P", "A"), ("S", "I"))
"""The patient directions of +x, -x, +y, -y, +z and -z in LPS, the frame the medical readers
turn volumes onto (:mod:`mspp.io._orient`)."""

AXIS_COLOURS = ((235, 85, 70), (95, 205, 95), (95, 150, 255))
TEXT = (255, 255, 255)
OUTLINE = (0, 0, 0)
CHECKER = ((200, 200, 200), (120, 120, 120))


def parse_overlays(value: str | Sequence[str] | None) -> tuple[str, ...]:
    """Overlay names as a tuple in :data:`OVERLAYS` order: a comma list (``colorbar,axes``),
    ``none`` (or ``""``, ``None``) for none, or a sequence of names; :class:`InputError` for an
    unknown name."""
    if value is None:
        return ()
    names = value.split(",") if isinstance(value, str) else list(value)
    names = [str(n).strip() for n in names if str(n).strip()]
    if names == ["none"]:
        return ()
    unknown = [n for n in names if n not in OVERLAYS]
    if unknown:
        raise InputError(
            f"unknown overlay {unknown[0]!r}; give a comma list of {', '.join(OVERLAYS)}, or none"
        )
    return tuple(n for n in OVERLAYS if n in names)


def font_size(size: Sequence[int]) -> int:
    """The label height in pixels for an image of ``size`` ``(W, H)``: 1/36 of the smaller
    side (16 px at 512, 32 at 1024), at least 9."""
    return max(9, round(min(size) / 32))


@functools.lru_cache(maxsize=16)
def _font(px: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=px)


def nice(x: float, down: bool = True) -> float:
    """The largest (``down``) or smallest number of the form 1, 2 or 5 x 10^k not above (not
    below) ``x`` > 0."""
    k = math.floor(math.log10(x))
    for m in (10, 5, 2, 1) if down else (1, 2, 5, 10):
        v = m * 10.0**k
        if (v <= x * (1 + 1e-9)) if down else (v >= x * (1 - 1e-9)):
            return v
    return 10.0**k if down else 10.0 ** (k + 1)


def _project(camera: Camera, extents: np.ndarray, size: Sequence[int], p) -> np.ndarray:
    """World points ``p`` (N x 3) as image pixels ``(x, y)``, y down, pixel centres at
    ``i + 0.5`` (the renderer's projection)."""
    w, h = size
    vp = camera.projection_matrix(extents, w / h) @ camera.view_matrix(extents)
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    clip = np.c_[p, np.ones(len(p))] @ vp.T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h]


# -- scale bar --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScaleBar:
    """A scale bar: ``length`` physical units drawn ``pixels`` long from ``start`` (image
    pixels, the bar's left end at its centre line), labelled ``label``."""

    length: float
    unit: str
    pixels: float
    start: tuple[float, float]

    @property
    def label(self) -> str:
        return f"{self.length:g} {self.unit}"


def units(volume: Volume) -> str:
    """The unit of the volume's spacing: the file's (``meta["units"]``: NRRD ``space units``,
    NIfTI ``xyzt_units``, DICOM's millimetres), else ``voxels`` for a spacing of 1, else
    ``units``."""
    unit = volume.meta.get("units")
    if unit:
        return unit
    return "voxels" if tuple(volume.spacing) == (1.0, 1.0, 1.0) else "units"


def pixels_per_unit(volume: Volume, camera: Camera, size: Sequence[int]) -> float:
    """Image pixels per physical unit (of the spacing) across the view, in the plane through
    the camera's target facing it: exact everywhere for an orthographic camera, for a
    perspective one at the target's depth (nearer parts look larger, farther smaller)."""
    extents = volume.extents
    world_per_unit = 1.0 / float(np.max(np.asarray(volume.dims) * np.asarray(volume.spacing)))
    target = np.asarray(camera.target, dtype=np.float64)
    right = camera.basis()[0]
    a, b = _project(camera, extents, size, [target, target + right * 0.1])
    return float(np.hypot(*(b - a))) / 0.1 * world_per_unit


def scale_bar(volume: Volume, camera: Camera, size: Sequence[int]) -> ScaleBar:
    """The scale bar of the view: the longest 1, 2 or 5 x 10^k physical units no longer than a
    quarter of the image's width (:func:`pixels_per_unit`), at the bottom left."""
    w, h = size
    per_unit = pixels_per_unit(volume, camera, size)
    length = nice(0.25 * w / per_unit)
    fs = font_size(size)
    return ScaleBar(length, units(volume), length * per_unit, (float(fs), float(h - fs)))


# -- orientation marker -----------------------------------------------------------------------


def patient_axes(volume: Volume) -> bool:
    """Whether the volume's axes are patient directions (LPS): a DICOM series, a NIfTI file, a
    NRRD with a patient ``space`` and directions (the readers record ``meta["axes"]``)."""
    return volume.meta.get("axes") == "LPS"


@dataclass(frozen=True)
class AxisLine:
    """One line of the orientation marker: from ``start`` to ``end`` (image pixels), labelled
    ``label``; ``toward`` is how much it points at the viewer (the eye-space z of its unit
    direction; negative: into the screen)."""

    axis: int
    label: str
    start: tuple[float, float]
    end: tuple[float, float]
    toward: float


def axes_marker(volume: Volume, camera: Camera, size: Sequence[int]) -> list[AxisLine]:
    """The orientation marker: the world axes turned by the camera's view rotation (no
    perspective), ``radius`` = 1/12 of the smaller side long, about a centre at the bottom
    right; in the order to draw them (farthest first).

    For x/y/z data the positive axes, labelled ``x``, ``y``, ``z``. For patient data
    (:func:`patient_axes`) each axis's end that points towards the viewer, labelled with that
    patient direction (L or R, P or A, S or I), so the letters read as the sides of the
    patient one sees.
    """
    w, h = size
    fs = font_size(size)
    radius = min(w, h) / 12
    cx, cy = w - fs - 1.6 * fs - radius, h - fs - 1.6 * fs - radius
    b = camera.basis()  # rows: right, up, back, in world coordinates
    patient = patient_axes(volume)
    lines = []
    for i in range(3):
        right, up, back = b[0, i], b[1, i], b[2, i]
        sign = -1.0 if patient and back < 0 else 1.0
        label = PATIENT_LETTERS[i][sign < 0] if patient else "xyz"[i]
        end = (cx + sign * radius * right, cy - sign * radius * up)
        lines.append(AxisLine(i, label, (cx, cy), end, sign * back))
    return sorted(lines, key=lambda line: line.toward)


# -- colour bar -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ColorBar:
    """The colour bar: the colour strip ``(x0, y0, x1, y1)`` (pixels, exclusive ends), the
    opacity strip beside it, the value window and the ticks ``(value, y, text)``; the window's
    ``lo`` at the centre of the bottom row, ``hi`` at the top row's."""

    colour: tuple[int, int, int, int]
    opacity: tuple[int, int, int, int]
    window: tuple[float, float]
    ticks: tuple[tuple[float, float, str], ...]

    def value_at(self, y: float) -> float:
        """The data value of image row ``y`` (its centre) on the bar."""
        lo, hi = self.window
        return lo + (hi - lo) * self.s_at(y)

    def s_at(self, y: float) -> float:
        """The transfer function's ``s`` of row ``y`` on the bar."""
        _, y0, _, y1 = self.colour
        return (y1 - 1 - y) / (y1 - 1 - y0)

    def y_of(self, value: float) -> float:
        """The row (centre) of a data value."""
        lo, hi = self.window
        _, y0, _, y1 = self.colour
        return (y1 - 1) - (value - lo) / (hi - lo) * (y1 - 1 - y0)


def ticks(lo: float, hi: float, count: int = 5) -> list[float]:
    """Round values in ``[lo, hi]``, multiples of a 1, 2 or 5 x 10^k step: of the steps near
    ``(hi - lo) / (count - 1)``, the one giving the number of values nearest ``count`` (the
    coarser on a tie)."""

    def values(step: float) -> list[float]:
        first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
        return [k * step for k in range(first, last + 1)]

    k = math.floor(math.log10((hi - lo) / (count - 1)))
    steps = [m * 10.0**e for e in range(k + 2, k - 2, -1) for m in (5, 2, 1)]  # coarse first
    return min((values(st) for st in steps), key=lambda v: abs(len(v) - count))


def _tick_text(values: Sequence[float]) -> list[str]:
    """Tick values as text with the decimals their step needs (``0``, ``0.25``, ``1e+04``)."""
    if len(values) < 2:
        return [f"{v:g}" for v in values]
    step = abs(values[1] - values[0])
    big = max(abs(v) for v in values)
    if big >= 1e5 or (big > 0 and big < 1e-3):
        return [f"{v:.3g}" for v in values]
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    return [f"{v:.{decimals}f}" if abs(v) > step * 1e-6 else "0" for v in values]


def colorbar(volume: Volume, size: Sequence[int]) -> ColorBar:
    """The colour bar's geometry at the right, in the upper part of the image, for the
    volume's value window (:attr:`~mspp.Volume.effective_window`): 45 % of the image's height,
    strips one label high wide each, tick labels on the right."""
    w, h = size
    fs = font_size(size)
    lo, hi = volume.effective_window
    values = ticks(lo, hi)
    texts = _tick_text(values)
    font = _font(fs)
    label_w = max(font.getbbox(t)[2] for t in texts) if texts else 0
    strip = max(6, round(0.8 * fs))
    x1 = w - fs - label_w - round(0.6 * fs)  # the tick marks and labels right of it
    x0 = x1 - 2 * strip
    y0 = fs
    y1 = y0 + max(16, round(0.45 * h))
    bar = ColorBar((x0, y0, x0 + strip, y1), (x0 + strip, y0, x1, y1), (lo, hi), ())
    return ColorBar(
        bar.colour,
        bar.opacity,
        bar.window,
        tuple((v, bar.y_of(v), t) for v, t in zip(values, texts, strict=True)),
    )


def tf_srgb(tf: TransferFunction, s: np.ndarray) -> np.ndarray:
    """The transfer function's sRGB colour (0..1) at ``s``: its control points interpolated,
    as its lookup table is (:meth:`~mspp.TransferFunction.lut` in linear light)."""
    c = np.asarray(tf.color)
    return np.stack([np.interp(s, c[:, 0], c[:, k]) for k in (1, 2, 3)], axis=-1)


def tf_opacity(tf: TransferFunction, s: np.ndarray) -> np.ndarray:
    o = np.asarray(tf.opacity)
    return np.interp(s, o[:, 0], o[:, 1])


# -- drawing ----------------------------------------------------------------------------------


class _Canvas:
    """A straight-alpha RGBA layer drawn with Pillow: colour and coverage kept apart (an RGB
    image and an L mask), so antialiased edges over nothing keep their colour."""

    def __init__(self, size: Sequence[int]):
        from PIL import Image, ImageDraw

        self.rgb = Image.new("RGB", tuple(size), (0, 0, 0))
        self.mask = Image.new("L", tuple(size), 0)
        self.draw_rgb = ImageDraw.Draw(self.rgb)
        self.draw_mask = ImageDraw.Draw(self.mask)

    def line(self, points, colour, width: int) -> None:
        self.draw_rgb.line(points, fill=colour, width=width)
        self.draw_mask.line(points, fill=255, width=width)

    def rect(self, box, colour, outline=None) -> None:
        if box[2] < box[0] or box[3] < box[1]:  # nothing to fill (a bar under a pixel long)
            return
        self.draw_rgb.rectangle(box, fill=colour, outline=outline)
        self.draw_mask.rectangle(box, fill=255, outline=255 if outline else None)

    def text(self, xy, text: str, fs: int, anchor: str, colour=TEXT) -> None:
        font = _font(fs)
        stroke = max(1, fs // 8)
        kw = dict(font=font, anchor=anchor, stroke_width=stroke)
        self.draw_rgb.text(xy, text, fill=colour, stroke_fill=OUTLINE, **kw)
        self.draw_mask.text(xy, text, fill=255, stroke_fill=255, **kw)

    def paste(self, pixels: np.ndarray, x0: int, y0: int) -> None:
        """Opaque sRGB ``pixels`` (uint8, H x W x 3) with their top left at ``(x0, y0)``."""
        from PIL import Image

        self.rgb.paste(Image.fromarray(pixels, "RGB"), (x0, y0))
        self.mask.paste(255, (x0, y0, x0 + pixels.shape[1], y0 + pixels.shape[0]))

    def array(self) -> np.ndarray:
        rgba = self.rgb.copy()
        rgba.putalpha(self.mask)
        return np.asarray(rgba)


def _draw_colorbar(c: _Canvas, bar: ColorBar, tf: TransferFunction, fs: int) -> None:
    x0, y0, xm, y1 = bar.colour
    x1 = bar.opacity[2]
    rows = np.arange(y0, y1)
    s = np.clip(np.array([bar.s_at(y) for y in rows]), 0.0, 1.0)
    rgb = tf_srgb(tf, s)
    colour = np.round(rgb * 255).astype(np.uint8)
    c.rect((x0 - 1, y0 - 1, x1, y1), OUTLINE)  # a dark frame one pixel wide
    c.paste(np.repeat(colour[:, None, :], xm - x0, axis=1), x0, y0)
    # the opacity strip: the colour over a checkerboard with the function's opacity (of one
    # reference step: what a voxel-thick layer of that value lets through)
    cell = max(2, (x1 - xm) // 2)
    yy, xx = np.mgrid[y0:y1, xm:x1]
    checker = np.where(((yy - y0) // cell + (xx - xm) // cell) % 2 == 0, 0, 1)
    back = np.asarray(CHECKER, dtype=np.float64)[checker]
    a = tf_opacity(tf, s)[:, None, None]
    mixed = rgb[:, None, :] * 255 * a + back * (1 - a)
    c.paste(np.round(mixed).astype(np.uint8), xm, y0)
    tick = max(3, fs // 3)
    width = max(1, fs // 12)
    for _, y, text in bar.ticks:
        yr = round(y)
        c.line([(x1, yr), (x1 + tick, yr)], TEXT, width)
        c.text((x1 + tick + max(2, fs // 5), yr), text, fs, "lm")


def _draw_scale_bar(c: _Canvas, bar: ScaleBar, fs: int) -> None:
    x, y = bar.start
    thick = max(2, round(fs / 5))
    x0, x1 = round(x), round(x + bar.pixels)
    y0 = round(y - thick / 2)
    end = max(3, fs // 3)
    c.rect((x0 - 1, y0 - 1, x1, y0 + thick), OUTLINE)
    c.rect((x0, y0, x1 - 1, y0 + thick - 1), TEXT)
    for xe in (x0, x1 - thick):  # end ticks, up from the bar
        c.rect((xe - 1, y0 - end - 1, xe + thick, y0), OUTLINE)
        c.rect((xe, y0 - end, xe + thick - 1, y0), TEXT)
    c.text(((x0 + x1) / 2, y0 - end - max(2, fs // 5)), bar.label, fs, "mb")


def _draw_axes(c: _Canvas, lines: list[AxisLine], fs: int) -> None:
    width = max(2, round(fs / 6))
    for line in lines:
        colour = AXIS_COLOURS[line.axis]
        if line.toward < 0:  # pointing into the screen: dimmed
            colour = tuple(round(0.55 * v) for v in colour)
        c.line([line.start, line.end], OUTLINE, width + 2)
        c.line([line.start, line.end], colour, width)
    for line in lines:
        d = np.subtract(line.end, line.start)
        n = float(np.hypot(*d))
        off = d / n * 0.75 * fs if n > 1e-6 else np.zeros(2)
        c.text(tuple(np.add(line.end, off)), line.label, fs, "mm", AXIS_COLOURS[line.axis])


def layer(
    size: Sequence[int],
    volume: Volume,
    tf: TransferFunction,
    camera: Camera,
    overlays: Sequence[str] = OVERLAYS,
) -> np.ndarray:
    """The overlays ``overlays`` (:data:`OVERLAYS` names) for an image of ``size`` ``(W, H)``
    of ``volume`` through ``tf`` seen by ``camera``: an ``(H, W, 4)`` uint8 straight-alpha
    RGBA layer (alpha 0 where nothing is drawn)."""
    overlays = parse_overlays(overlays)
    w, h = (int(x) for x in size)
    c = _Canvas((w, h))
    fs = font_size((w, h))
    if "colorbar" in overlays:
        _draw_colorbar(c, colorbar(volume, (w, h)), tf, fs)
    if "scale" in overlays:
        _draw_scale_bar(c, scale_bar(volume, camera, (w, h)), fs)
    if "axes" in overlays:
        _draw_axes(c, axes_marker(volume, camera, (w, h)), fs)
    return c.array()


def compose(image: np.ndarray, over: np.ndarray) -> np.ndarray:
    """``over`` (straight-alpha RGBA uint8) composited over ``image`` (RGB or straight RGBA
    uint8, same height and width) on the sRGB values: a new array of ``image``'s shape."""
    if image.shape[:2] != over.shape[:2]:
        raise InputError(f"overlay layer {over.shape[:2]} does not match image {image.shape[:2]}")
    a = over[..., 3:4].astype(np.float32) / 255
    top = over[..., :3].astype(np.float32)
    base = image[..., :3].astype(np.float32)
    if image.shape[-1] == 3 or np.all(image[..., 3] == 255):
        rgb = top * a + base * (1 - a)
        out = image.copy()
        out[..., :3] = np.round(rgb).astype(np.uint8)
        return out
    ab = image[..., 3:4].astype(np.float32) / 255
    ao = a + ab * (1 - a)
    with np.errstate(invalid="ignore", divide="ignore"):
        rgb = np.where(ao > 0, (top * a + base * ab * (1 - a)) / ao, base)  # untouched: kept
    return np.concatenate([np.round(rgb), np.round(ao * 255)], axis=-1).astype(np.uint8)


def draw(
    image: np.ndarray,
    volume: Volume,
    tf: TransferFunction,
    camera: Camera,
    overlays: Sequence[str] = OVERLAYS,
) -> np.ndarray:
    """``image`` (a render of ``volume`` through ``tf`` seen by ``camera``) with the overlays
    composited over it (:func:`layer`, :func:`compose`); ``image`` itself is not changed."""
    if not parse_overlays(overlays):
        return image
    h, w = image.shape[:2]
    return compose(image, layer((w, h), volume, tf, camera, overlays))
