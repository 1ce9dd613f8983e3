"""Image regression across a refactoring: every method x every illumination variant on two
datasets, written to PNGs, and a comparison of two such folders.

    .venv/bin/python tools/image_regression.py write DIR [--fresh] [--slice-cut gpu]
    .venv/bin/python tools/image_regression.py compare OLD NEW [--tolerance 1]

Run ``write`` on the code before a change (e.g. in a ``git worktree`` of the old commit, with
``PYTHONPATH=OLD_CHECKOUT/src``) and after it, then ``compare``: it prints the largest channel
difference (in 1/255) of every case and exits 1 when one exceeds the tolerance. The images are
not committed. Only the public API is used, so the same script runs on old and new code
(``--slice-cut`` sets ``Renderer.slice_cut`` where the code has it: ``gpu`` renders llvmpipe's
images with the polygons cut in the vertex shader, which ``auto`` leaves to the CPU there).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

import mspp

DATASETS = Path(__file__).resolve().parents[1].parent / "shared" / "datasets"
SIZE = (192, 160)  # not square: catches transposed viewports
SLICES = 192

# dataset file, transfer function, whether to mask a block of it (NaN: the validity channel)
DATA = {
    "engine": ("engine.nrrd", "engine", False),
    "bonsai": ("bonsai.nrrd", "ct-soft", False),
    "engine-nan": ("engine.nrrd", "engine", True),
}


def _load(fname: str, nan: bool):
    vol = mspp.load(DATASETS / fname)
    window = vol.suggested_window()
    if nan:  # float32 with a block of NaN (masked when rendered)
        a = np.asarray(vol.data, dtype=np.float32).copy()
        nz, ny, nx = a.shape
        a[nz // 3 : nz // 2, ny // 4 : ny // 2, nx // 3 : 2 * nx // 3] = np.nan
        vol = mspp.Volume(a, spacing=vol.spacing)
    return vol.with_window(window)


# method, slices per pass (None: the method has none)
METHODS = [
    ("view-aligned", None),
    ("half-angle", None),
    ("mspp", 4),
    ("mspp", 8),
    ("mspp-fused", 4),
    ("mspp-fused", 16),
    ("mip", None),
]


def variants():
    """``(name, render keywords)`` for every illumination variant."""
    plate = mspp.Mesh.box((0.36, -0.3, -0.2), (0.44, 0.25, 0.3), color=(0.8, 0.4, 0.3))
    yield "shadows", {}
    yield "no-shadows", {"shadows": False}
    yield "point-light", {"light": mspp.PointLight(position=(1.2, 1.4, 1.6), space="world")}
    yield "surfaces", {"meshes": [plate], "ground": True}
    yield (
        "surfaces-point",
        {
            "meshes": [plate],
            "ground": True,
            "light": mspp.PointLight(position=(0.9, 1.6, 1.1), space="world"),
        },
    )
    yield "translucency", {"illumination": mspp.Illumination(translucency=0.5)}
    yield "tint", {"illumination": mspp.Illumination(shadow_tint=(1.0, 0.6, 0.3))}
    yield "phong", {"illumination": mspp.Illumination(shading="phong")}
    yield "float16", {"precision": "float16"}
    # point-sampled slices (the paper's), cropped and clipped frames, each way
    yield "point-sampled", {"preintegrate": False}
    yield (
        "point-sampled-point-light",
        {"preintegrate": False, "light": mspp.PointLight(position=(1.2, 1.4, 1.6), space="world")},
    )
    yield "crop", {"crop": (0.1, 0.85, 0.0, 0.8, 0.15, 1.0)}
    yield "clip", {"clip_planes": ((0.6, 0.3, 0.7, 0.05),)}
    yield "clip-point-sampled", {"clip_planes": ((0.6, 0.3, 0.7, 0.05),), "preintegrate": False}
    yield (
        "orthographic",
        {"camera": mspp.Camera(azimuth=200, elevation=-25, projection="orthographic")},
    )


def _renderer(cut: str | None) -> mspp.Renderer:
    r = mspp.Renderer(size=SIZE)
    if cut is not None and hasattr(r, "slice_cut"):
        r.slice_cut = cut
    return r


def write(out: Path, fresh: bool, cut: str | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    shared = None if fresh else _renderer(cut)
    for dname, (fname, tf, nan) in DATA.items():
        vol = _load(fname, nan)
        for method, n in METHODS:
            for vname, kw in variants():
                kw = {"camera": mspp.Camera(azimuth=40, elevation=25), **kw}
                if n is not None:
                    kw["slices_per_pass"] = n
                r = shared or _renderer(cut)
                img = r.render(vol, tf=tf, method=method, slices=SLICES, **kw)
                name = f"{dname}-{method}{'' if n is None else f'-n{n}'}-{vname}.png"
                Image.fromarray(img).save(out / name)
                print(name, r.stats.passes, flush=True)
                if r is not shared:
                    r.release()
    if shared is not None:
        shared.release()


def compare(old: Path, new: Path, tolerance: int) -> int:
    worst = 0
    names = sorted(p.name for p in old.glob("*.png"))
    missing = [n for n in names if not (new / n).exists()]
    for n in names:
        if n in missing:
            continue
        a = np.asarray(Image.open(old / n), dtype=np.int16)
        b = np.asarray(Image.open(new / n), dtype=np.int16)
        d = int(np.abs(a - b).max())
        worst = max(worst, d)
        flag = "  <-- over tolerance" if d > tolerance else ""
        print(f"{d:4d}  {n}{flag}")
    print(f"{len(names) - len(missing)} images compared, largest difference {worst}/255")
    if missing:
        print(f"missing in {new}: {', '.join(missing)}")
    return 1 if worst > tolerance or missing else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write")
    w.add_argument("dir", type=Path)
    w.add_argument(
        "--fresh",
        action="store_true",
        help="a new Renderer for every image (by default one renders all, as a viewer would)",
    )
    w.add_argument("--slice-cut", choices=("auto", "gpu", "cpu"), help="Renderer.slice_cut")
    c = sub.add_parser("compare")
    c.add_argument("old", type=Path)
    c.add_argument("new", type=Path)
    c.add_argument("--tolerance", type=int, default=1)
    a = p.parse_args()
    if a.cmd == "write":
        write(a.dir, a.fresh, a.slice_cut)
        return 0
    return compare(a.old, a.new, a.tolerance)


if __name__ == "__main__":
    sys.exit(main())
