"""What every peer shares: the frame-by-frame interleaving of the peer's frames with mspp's over
one orbit, the measurements made from them, and the image comparisons.

A peer module supplies one callable that renders a view (``(camera, shadows) -> image``, with its
GPU and wall ms) and the mspp cases to set beside it; :func:`interleave` runs them all, frame ``i``
of every run before frame ``i + 1`` of any, so load from elsewhere falls on all alike.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ...errors import MsppError
from ...renderer import FrameStats, Renderer
from ...scene import Camera, linear_to_srgb
from ..cases import Case
from ..runner import Advance, BenchScene, Measurement, RunOptions, orbit, render_case

__all__ = [
    "Interleaved",
    "PeerFrame",
    "image_agreement",
    "importable",
    "interleave",
    "linear8_to_srgb8",
    "not_installed",
    "side_by_side",
    "silhouette_box",
]

PeerFrame = Callable[[Camera, bool], tuple[np.ndarray, float, float]]
"""Renders one peer frame of a view, shadows on or off: ``(image, gpu_ms, wall_ms)``."""


@dataclass
class Interleaved:
    """The frames of one scene at one slice count, keyed by ``(label, shadows)``."""

    times: dict[tuple[str, bool], list[tuple[float, float]]] = field(default_factory=dict)
    stats: dict[tuple[str, bool], FrameStats] = field(default_factory=dict)
    first: dict[tuple[str, bool], np.ndarray] = field(default_factory=dict)

    def measurements(
        self, scene: BenchScene, table: str, n: int, cases: Sequence[Case], peer: str, label: str
    ) -> list[Measurement]:
        """One :class:`Measurement` per run; the peer's has ``renderer=peer`` and no counts."""
        out = []
        for (key, shadows), ts in self.times.items():
            s = self.stats.get((key, shadows))
            case = next((c for c in cases if c.label == key), None)
            out.append(
                Measurement(
                    dataset=scene.name,
                    table=table,
                    label=key if case is None else f"mspp {key}",
                    description=label if case is None else case.description,
                    renderer=peer if case is None else "mspp",
                    method="ray casting" if case is None else case.method,
                    slices_per_pass=1 if case is None else case.slices_per_pass,
                    shadows=shadows,
                    slices=n,
                    gpu_ms=tuple(t[0] for t in ts),
                    wall_ms=tuple(t[1] for t in ts),
                    passes=None if s is None else s.passes,
                    target_switches=None if s is None else s.target_switches,
                    draw_calls=None if s is None else s.draw_calls,
                    buffer_bytes=None if s is None else s.buffer_bytes,
                )
            )
        return out


def interleave(
    r: Renderer,
    scene: BenchScene,
    n: int,
    opts: RunOptions,
    cases: Sequence[Case],
    peer: PeerFrame,
    label: str,
    shadow_modes: Sequence[bool],
    advance: Advance | None = None,
    tag: str = "peer",
) -> Interleaved:
    """Render every mspp case and the peer, each with every shadow mode, over the orbit.

    Warm-up frames first (``opts.warmup``, views of the orbit from its start), then the timed
    frames at the orbit's ``opts.frames`` views; the first timed frame of each run is kept.
    mspp's context is made current around each of its frames (the peer's is current after a
    peer frame).
    """
    views = orbit(scene.camera, opts.frames)
    runs = [(case, shadows) for case in (*cases, None) for shadows in shadow_modes]
    out = Interleaved(times={(c.label if c else label, s): [] for c, s in runs})
    for i in range(opts.warmup + opts.frames):
        timed = i >= opts.warmup
        view = views[(i - opts.warmup) % len(views)] if timed else views[i % len(views)]
        for case, shadows in runs:
            key = (case.label if case else label, shadows)
            if case is None:
                img, gpu, wall = peer(view, shadows)
            else:
                with r.ctx:
                    c = Case(case.label, case.method, case.slices_per_pass, shadows)
                    img = render_case(r, scene, c, n, view, opts)
                gpu, wall = r.stats.gpu_ms, r.stats.wall_ms
                out.stats[key] = r.stats
            if timed:
                out.times[key].append((gpu, wall))
                if i == opts.warmup:
                    out.first[key] = img
            if advance is not None:
                advance(f"{scene.name} {tag} {key[0]} N={n} {'timed' if timed else 'warm-up'}")
    return out


def linear8_to_srgb8(rgba: np.ndarray) -> np.ndarray:
    """An 8-bit image a peer composited in linear RGB (rows already top first) as mspp's output:
    sRGB 8-bit RGB, opaque alpha."""
    h, w = rgba.shape[:2]
    out = np.empty((h, w, 4), np.uint8)
    out[..., :3] = np.round(linear_to_srgb(rgba[..., :3] / 255.0) * 255)
    out[..., 3] = 255
    return out


def _cover(image: np.ndarray, background: Sequence[float]) -> np.ndarray:
    """Pixels that differ from the (sRGB) background by more than 8/255 in some channel."""
    bg = np.round(np.asarray(background) * 255).astype(np.int32)
    return (np.abs(image[..., :3].astype(np.int32) - bg) > 8).any(axis=-1)


def image_agreement(a: np.ndarray, b: np.ndarray, background: Sequence[float]) -> dict:
    """How alike two renderings are: mean absolute difference of the RGB values (0..255), the
    share of pixels that differ by more than 32/255 in some channel, and the intersection over
    union of the pixels each covers (differs from the background by more than 8/255)."""
    diff = np.abs(a[..., :3].astype(np.int32) - b[..., :3].astype(np.int32))
    cover_a, cover_b = _cover(a, background), _cover(b, background)
    union = np.logical_or(cover_a, cover_b).sum()
    return {
        "mean_abs": float(diff.mean()),
        "far": float((diff > 32).any(axis=-1).mean()),
        "iou": float(np.logical_and(cover_a, cover_b).sum() / union) if union else 1.0,
    }


def silhouette_box(image: np.ndarray, background: Sequence[float]) -> tuple[int, int, int, int]:
    """``(row0, row1, col0, col1)`` (inclusive) of the pixels an image covers; raises
    ``ValueError`` when it covers none."""
    rows, cols = np.nonzero(_cover(image, background))
    if rows.size == 0:
        raise ValueError("the image is all background")
    return int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max())


def side_by_side(tiles: Sequence[tuple[str, np.ndarray]], columns: int, path, title: str) -> None:
    """Save captioned images on one sheet, ``columns`` to a row, under ``title`` (PNG)."""
    from PIL import Image, ImageDraw

    h, w = tiles[0][1].shape[:2]
    # tiles 240..360 pixels wide: small files, room for the captions
    scale = min(max(1.0, 240 / w), 360 / max(w, h))
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    pad = 18
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (columns * tw, rows * (th + pad) + pad), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    draw.text((4, 2), title, fill=(0, 0, 0))
    for i, (caption, image) in enumerate(tiles):
        x, y = (i % columns) * tw, pad + (i // columns) * (th + pad)
        tile = Image.fromarray(image[..., :3]).resize((tw, th), Image.LANCZOS)
        sheet.paste(tile, (x, y + pad))
        draw.text((x + 4, y + 3), caption, fill=(0, 0, 0))
    sheet.save(path, optimize=True)


def importable(*modules: str) -> bool:
    """Whether every one of ``modules`` can be imported (a peer's ``available()``)."""
    try:
        for name in modules:
            importlib.import_module(name)
    except ImportError:
        return False
    return True


def not_installed(peer: str, packages: str) -> MsppError:
    """The one-line error of ``--peers PEER`` without its packages (a peer's ``require()``)."""
    return MsppError(
        f"--peers {peer} needs {packages}, not installed here: pip install 'mspp[bench]'"
    )
