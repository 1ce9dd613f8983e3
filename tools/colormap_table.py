"""Write src/mspp/data/colormaps.json: the colour maps mspp knows without matplotlib.

viridis, plasma, inferno and magma are matplotlib's ListedColormaps (256 entries each, by
Nathaniel J. Smith, Stefan van der Walt and, for viridis, Eric Firing; CC0), stored as 16-bit
sRGB hex (4 digits a channel). Run with matplotlib installed:
``.venv/bin/python tools/colormap_table.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np

NAMES = ("viridis", "plasma", "inferno", "magma")
OUT = Path(__file__).resolve().parents[1] / "src" / "mspp" / "data" / "colormaps.json"


def main() -> None:
    table = {
        "_source": f"matplotlib {matplotlib.__version__}: the ListedColormap entries as"
        " 16-bit sRGB hex, 4 digits a channel; viridis, plasma, inferno, magma by Nathaniel J."
        " Smith, Stefan van der Walt and (viridis) Eric Firing, released under CC0 (public"
        " domain dedication)",
        "_regenerate": ".venv/bin/python tools/colormap_table.py",
    }
    for name in NAMES:
        rgb = np.round(matplotlib.colormaps[name](np.arange(256))[:, :3] * 65535).astype(int)
        table[name] = "".join(f"{r:04x}{g:04x}{b:04x}" for r, g, b in rgb)
    OUT.write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
