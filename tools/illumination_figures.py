"""Regenerate docs/illumination.md's figures and tables (llvmpipe or any GPU).

    .venv/bin/python tools/illumination_figures.py [--datasets ../shared/datasets]

Writes docs/images/compare-{engine,bonsai,aneurism}.png (half-angle next to MSPP n = 2..6,
hard shadows and translucency 0.5, with difference images and PSNR, as the paper's Fig. 7 and
9) and prints the Markdown tables: how far MSPP and fused MSPP depart from half-angle as the
translucency and n grow, and what the light-buffer resolution costs.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from PIL import Image

import mspp
from mspp import Illumination
from mspp.figures import compare, psnr

ROOT = Path(__file__).resolve().parents[1]
SCENES = {  # dataset: (transfer function, camera)
    "engine": ("engine", mspp.Camera(azimuth=40, elevation=30)),
    "bonsai": ("grayscale", mspp.Camera(azimuth=20, elevation=10)),
    "aneurism": ("grayscale", mspp.Camera(azimuth=30, elevation=20)),
}


def figures(datasets: Path, size: int) -> None:
    for name, (tf, cam) in SCENES.items():
        vol = mspp.load(datasets / f"{name}.nrrd")
        vol = vol.with_window(vol.suggested_window())
        rows = []
        with mspp.Renderer(size=(size, size)) as r:
            for f in (0.0, 0.5):
                fig, scores = compare(
                    r,
                    vol,
                    tf=tf,
                    camera=cam,
                    slices=256,
                    light_size=size,
                    illumination=Illumination(translucency=f),
                )
                rows.append(fig)
                print(
                    f"{name} translucency {f}: "
                    + ", ".join(f"n={n} {db:.1f} dB" for n, db in scores.items())
                )
        out = ROOT / "docs" / "images" / f"compare-{name}.png"
        Image.fromarray(np.concatenate(rows, axis=0)[..., :3]).save(out, optimize=True)
        print(f"wrote {out.relative_to(ROOT)}")


def translucency_table(datasets: Path) -> None:
    vol = mspp.load(datasets / "engine.nrrd")
    cases = [("mspp", n) for n in (2, 4, 6, 8)] + [("mspp-fused", n) for n in (8, 16, 32)]
    print("\n| translucency | " + " | ".join(f"{m} n={n}" for m, n in cases) + " |")
    print("|---|" + "---|" * len(cases))
    with mspp.Renderer(size=(256, 256)) as r:
        for f in (0.0, 0.25, 0.5, 1.0):
            kw = dict(
                tf="engine", slices=256, light_size=256, illumination=Illumination(translucency=f)
            )
            ref = r.render(vol, method="half-angle", **kw)
            cells = [psnr(ref, r.render(vol, method=m, slices_per_pass=n, **kw)) for m, n in cases]
            print(f"| {f} | " + " | ".join(f"{c:.1f}" for c in cells) + " |")


def light_size_table(datasets: Path) -> None:
    vol = mspp.load(datasets / "engine.nrrd")
    print("\n| light buffer | PSNR vs 1024 (dB) | PSNR vs 512 (dB) | GPU ms, mspp-fused n=16 |")
    print("|---|---|---|---|")
    with mspp.Renderer(size=(512, 512)) as r:
        kw = dict(tf="engine", slices=512, method="mspp-fused", slices_per_pass=16)
        ref = r.render(vol, light_size=1024, **kw)
        ref512 = r.render(vol, light_size=512, **kw)
        for size in (64, 128, 256, 512, 1024):
            times = []
            for _ in range(3):
                img = r.render(vol, light_size=size, **kw)
                times.append(r.stats.gpu_ms)
            print(
                f"| {size} x {size} | {psnr(ref, img):.1f} | {psnr(ref512, img):.1f}"
                f" | {np.nanmin(times):.0f} |"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--datasets", type=Path, default=ROOT.parent / "shared" / "datasets")
    p.add_argument("--size", type=int, default=160, help="figure tile size")
    args = p.parse_args()
    t0 = time.perf_counter()
    figures(args.datasets, args.size)
    translucency_table(args.datasets)
    light_size_table(args.datasets)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
