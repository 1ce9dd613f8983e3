"""The light volume's accuracy against half-angle, and docs/illumination.md's picture of it.

    .venv/bin/python tools/light_volume_figures.py [--datasets ../shared/datasets] [--size 512]

Prints the Markdown table of PSNR (dB) of fused MSPP reading the light volume (and view-aligned
slicing reading it) against half-angle at the same slice count, for Engine, Bonsai and the
stent CT at light-volume divisors 1, 2 (the default) and 4, with the light fixed in world
space; writes docs/images/light-volume-engine.png: half-angle, fused MSPP with the light
volume, and their difference times 8.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image

import mspp
from mspp.figures import psnr

ROOT = Path(__file__).resolve().parents[1]
SCENES = {  # dataset: (transfer function, camera)
    "engine": ("engine", mspp.Camera(azimuth=40, elevation=30)),
    "bonsai": ("grayscale", mspp.Camera(azimuth=20, elevation=10)),
    "stent_ct": ("ct-bone", mspp.Camera(azimuth=30, elevation=20, up="-z")),
}
DIVISORS = (1, 2, 4)
LIGHT = mspp.DirectionalLight(space="world")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--datasets", type=Path, default=ROOT.parent / "shared" / "datasets")
    p.add_argument("--size", type=int, default=512)
    args = p.parse_args()
    rows = []
    for name, (tf, cam) in SCENES.items():
        vol = mspp.load(args.datasets / f"{name}.nrrd")
        with mspp.Renderer(size=(args.size, args.size)) as r:
            kw = dict(tf=tf, camera=cam, light=LIGHT)
            ref = r.render(vol, method="half-angle", **kw)
            slices = r.stats.slices
            kw["slices"] = slices
            cells = []
            for d in DIVISORS:
                lv = dict(light_volume=True, light_volume_divisor=d)
                img = r.render(vol, method="mspp-fused", **kw, **lv)
                shape = "x".join(map(str, r.stats.light_volume_shape))
                mib = r.stats.light_volume_bytes / 2**20
                va = r.render(vol, method="view-aligned", **kw, **lv)
                cells.append(f"{psnr(img, ref):.1f} / {psnr(va, ref):.1f} ({shape}, {mib:.1f} MiB)")
                if name == "engine" and d == 2:
                    diff = np.abs(img[..., :3].astype(int) - ref[..., :3].astype(int)) * 8
                    diff = np.clip(diff, 0, 255).astype(np.uint8)
                    strip = np.concatenate([ref[..., :3], img[..., :3], diff], axis=1)
                    out = ROOT / "docs" / "images" / "light-volume-engine.png"
                    Image.fromarray(strip).save(out)
                    print(f"wrote {out}")
        rows.append(f"| {name} ({slices} slices) | " + " | ".join(cells) + " |")
    head = " | ".join(f"divisor {d}" for d in DIVISORS)
    print(f"| Dataset | {head} |")
    print("| --- |" + " ---: |" * len(DIVISORS))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
