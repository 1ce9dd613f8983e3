"""Before/after pictures of the default settings (issue 13): the tooth and Engine rendered by the
CLI at its defaults, by the code before the new defaults and by this checkout, and the translucency
strips 0 / 0.5 / 1 of both. ``docs/illumination.md`` shows them.

    git worktree add --detach /tmp/old-defaults 5214628   # the last commit before them
    .venv/bin/python tools/defaults_figures.py /tmp/old-defaults [DIR]   # default docs/images

Each picture is rendered in a subprocess by ``mspp render`` with only ``--size`` (and the options
a strip varies) given, so what a user of that code got by default is what is shown. Writes
``DIR/defaults-tooth.png`` (before | after, ``--tf ct-bone --no-shadows``: the slicing rings),
``DIR/defaults-engine.png`` (before | after) and ``DIR/defaults-translucency.png`` (Engine, rows
before / after, columns ``--translucency 0 / 0.5 / 1``), and prints the mean change that
translucency makes in each.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "datasets"
SIZE = "384x384"
CLI = "import sys; from mspp.cli import main; sys.exit(main(sys.argv[1:]))"


def render(src: Path, dataset: str, *options: str) -> np.ndarray:
    """The CLI's picture of ``dataset`` with ``options``, by the code under ``src``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "x.png"
        argv = ["render", str(DATA / dataset), "-o", str(out), "--size", SIZE, *options]
        env = {**os.environ, "PYTHONPATH": str(src)}
        subprocess.run([sys.executable, "-c", CLI, *argv], check=True, env=env)
        return np.asarray(Image.open(out).convert("RGB"))


def save(rows: list[list[np.ndarray]], path: Path) -> None:
    gap = 4
    h, w = rows[0][0].shape[:2]
    canvas = np.full(
        (len(rows) * (h + gap) - gap, len(rows[0]) * (w + gap) - gap, 3), 255, np.uint8
    )
    for i, row in enumerate(rows):
        for j, img in enumerate(row):
            canvas[i * (h + gap) : i * (h + gap) + h, j * (w + gap) : j * (w + gap) + w] = img
    Image.fromarray(canvas).save(path, optimize=True)
    print(f"wrote {path}")


def main(old: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    versions = {"before": old / "src", "after": ROOT / "src"}
    tooth = [
        render(src, "tooth.nrrd", "--tf", "ct-bone", "--no-shadows") for src in versions.values()
    ]
    save([tooth], out / "defaults-tooth.png")
    strips = {}
    for name, src in versions.items():
        strips[name] = [render(src, "engine.nrrd", "--translucency", f) for f in ("0", "0.5", "1")]
        base = strips[name][0].astype(float)
        for f, img in zip(("0.5", "1"), strips[name][1:], strict=True):
            change = np.abs(img.astype(float) - base).mean()
            print(f"{name}: translucency {f} against 0, mean change {change:.2f}/255")
    save([[strips["before"][0], strips["after"][0]]], out / "defaults-engine.png")
    save([strips["before"], strips["after"]], out / "defaults-translucency.png")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else ROOT / "docs" / "images")
