"""Figures of the paper: the attenuation-buffer inset (Fig. 7, 9) and the side-by-side
comparison of half-angle slicing and MSPP with difference images and PSNR.

NumPy and Pillow only; rendering goes through :class:`~mspp.renderer.Renderer`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw

from .renderer import Renderer
from .scene import Volume


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of two 8-bit RGB(A) images over RGB (inf if equal)."""
    d = a[..., :3].astype(np.float64) - b[..., :3].astype(np.float64)
    mse = float(np.mean(d * d))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def inset(image: np.ndarray, buffer: np.ndarray, fraction: float = 0.28) -> np.ndarray:
    """``image`` with the light buffer drawn as a grey inset at the bottom left (framed)."""
    h, w = image.shape[:2]
    side = max(8, round(fraction * min(h, w)))
    grey = Image.fromarray(np.round(np.clip(buffer, 0, 1) * 255).astype(np.uint8))
    grey = grey.resize((side, side), Image.BILINEAR).convert("RGBA")
    out = Image.fromarray(image)
    pad = max(2, side // 24)
    y0 = h - side - pad
    out.paste(grey, (pad, y0))
    ImageDraw.Draw(out).rectangle([pad - 1, y0 - 1, pad + side, y0 + side], outline=(255,) * 4)
    return np.asarray(out).copy()


def difference_image(a: np.ndarray, b: np.ndarray, gain: float = 10.0) -> np.ndarray:
    """``|a - b|`` over RGB, amplified by ``gain``, as an opaque RGBA image."""
    d = np.abs(a[..., :3].astype(np.int32) - b[..., :3].astype(np.int32)).max(axis=2)
    v = np.clip(d * gain, 0, 255).astype(np.uint8)
    return np.dstack([v, v, v, np.full_like(v, 255)])


def _label(tile: np.ndarray, text: str) -> np.ndarray:
    img = Image.fromarray(tile)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, 8 + 6 * len(text), 14], fill=(0, 0, 0, 180))
    draw.text((4, 2), text, fill=(255, 255, 255, 255))
    return np.asarray(img).copy()


def compare(
    renderer: Renderer,
    volume: Volume,
    *,
    slices_per_pass: Sequence[int] = (2, 3, 4, 5, 6),
    method: str = "mspp",
    with_inset: bool = True,
    **render_kwargs,
) -> tuple[np.ndarray, dict[int, float]]:
    """Half-angle next to ``method`` for each ``n``, over their difference images (x10).

    Returns the figure (top row: half-angle then each ``n``; bottom row: the differences to
    half-angle with their PSNR) and ``{n: PSNR in dB}``. The half-angle reference always has
    its own, exact shadows: with the light volume on (``light_volume=True``, or the
    renderer's settings) only ``method``'s images take it, so the figure measures the light
    volume against the shadows it stands in for.
    """
    ref = renderer.render(volume, method="half-angle", **{**render_kwargs, "light_volume": False})
    ref_buf = renderer.light_buffer()
    top = [_label(inset(ref, ref_buf) if with_inset and ref_buf is not None else ref, "half-angle")]
    bottom = [_label(np.zeros_like(ref) + np.array([0, 0, 0, 255], np.uint8), "difference x10")]
    scores: dict[int, float] = {}
    for n in slices_per_pass:
        img = renderer.render(volume, method=method, slices_per_pass=n, **render_kwargs)
        buf = renderer.light_buffer()
        scores[n] = psnr(ref, img)
        shown = inset(img, buf) if with_inset and buf is not None else img
        lv = " light volume" if renderer.stats.light_volume_bytes else ""
        top.append(_label(shown, f"{method} n={n}{lv}"))
        bottom.append(_label(difference_image(ref, img), f"PSNR {scores[n]:.1f} dB"))
    figure = np.concatenate([np.concatenate(top, axis=1), np.concatenate(bottom, axis=1)], axis=0)
    return figure, scores
