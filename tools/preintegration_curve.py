"""PSNR against slice count, point-sampled and pre-integrated (ALGORITHMS.md §8), for a transfer
function of one thin peak, and the pictures docs/illumination.md shows.

The scene is the one tests/test_preintegration.py checks: a smooth 64^3 field (a wavy sphere
distance), a TF peak 0.008 of the value range wide (a thin shell), fused MSPP n = 16, 128x128,
orbit view azimuth 30, elevation 20. The reference is 1024 point-sampled slices. It prints a
Markdown table and writes ``DIR/preintegration-psnr.png`` (the curve) and
``DIR/preintegration-peak.png`` (64 point-sampled | 64 pre-integrated | 256 point-sampled |
the reference, shadows on) and ``DIR/preintegration-tooth.png`` (:func:`tooth`).

Usage: ``.venv/bin/python tools/preintegration_curve.py [DIR]`` (default ``docs/images``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT))

from mspp import Camera, Renderer  # noqa: E402
from mspp.figures import psnr  # noqa: E402
from tests.test_preintegration import _peak_scene  # noqa: E402

SLICES = (32, 64, 128, 256, 512)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    vol, tf = _peak_scene(0.004)
    rows = []
    with Renderer(size=(128, 128)) as r:
        strips = {}
        for shadows in (False, True):
            kw = dict(
                tf=tf,
                camera=Camera(azimuth=30, elevation=20),
                shadows=shadows,
                light_size=128,
                method="mspp-fused",
                slices_per_pass=16,
                background=(0, 0, 0),
            )
            ref = r.render(vol, slices=1024, preintegrate=False, **kw)
            for n in SLICES:
                point = r.render(vol, slices=n, preintegrate=False, **kw)
                pre = r.render(vol, slices=n, preintegrate=True, **kw)
                rows.append((shadows, n, psnr(point, ref), psnr(pre, ref)))
                if shadows and n in (64, 256):
                    strips[n] = (point, pre)
            if shadows:
                strip = [strips[64][0], strips[64][1], strips[256][0], ref]
                Image.fromarray(np.concatenate(strip, axis=1)[..., :3]).save(
                    out / "preintegration-peak.png"
                )
    print("| shadows | slices | point-sampled PSNR (dB) | pre-integrated PSNR (dB) |")
    print("|---|---:|---:|---:|")
    for shadows, n, a, b in rows:
        print(f"| {'on' if shadows else 'off'} | {n} | {a:.1f} | {b:.1f} |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    for shadows, style in ((False, "-"), (True, "--")):
        sel = [row for row in rows if row[0] == shadows]
        label = "shadows" if shadows else "no shadows"
        ax.plot(
            [s[1] for s in sel], [s[2] for s in sel], "o" + style, c="C0", label=f"point, {label}"
        )
        ax.plot(
            [s[1] for s in sel],
            [s[3] for s in sel],
            "s" + style,
            c="C1",
            label=f"pre-integrated, {label}",
        )
    ax.set_xscale("log", base=2)
    ax.set_xlabel("slices")
    ax.set_ylabel("PSNR vs 1024 point-sampled (dB)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "preintegration-psnr.png")
    tooth(out)


def tooth(out: Path) -> None:
    """``DIR/preintegration-tooth.png``: the tooth at 128 slices, point-sampled | pre-integrated
    (``mspp render tooth.nrrd --tf ct-bone --no-shadows --slices 128 --size 384x384
    [--no-preintegration]``)."""
    import mspp

    vol = mspp.load(ROOT.parent / "shared" / "datasets" / "tooth.nrrd")
    with Renderer(size=(384, 384)) as r:
        kw = dict(tf="ct-bone", shadows=False, slices=128)
        pair = [r.render(vol, preintegrate=p, **kw)[..., :3] for p in (False, True)]
    Image.fromarray(np.concatenate(pair, axis=1)).save(out / "preintegration-tooth.png")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "images")
