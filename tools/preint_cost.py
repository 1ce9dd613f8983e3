"""What pre-integration costs a frame: the default Engine frame (256x256), pre-integrated and
point-sampled, CPU ms of the process, least of 4 (a benchmark, not a test).

    LP_NUM_THREADS=0 .venv/bin/python tools/preint_cost.py [DATASET]

With ``LP_NUM_THREADS=0`` llvmpipe rasterises in the calling thread, so the process's CPU time
is the frame's, whatever else loads the machine. To time another commit, run it with
``PYTHONPATH=CHECKOUT/src`` (a ``git worktree`` of that commit).
"""

from __future__ import annotations

import sys
import time

import mspp


def main(path: str) -> None:
    vol = mspp.load(path)
    with mspp.Renderer(size=(256, 256)) as r:
        for name, kw in (("pre-integrated", {}), ("point-sampled", {"preintegrate": False})):
            r.render(vol, tf="engine", **kw)  # programs, uploads
            times = []
            for _ in range(4):
                t = time.process_time()
                r.render(vol, tf="engine", **kw)
                times.append(time.process_time() - t)
            print(f"{name}: {min(times) * 1e3:.0f} ms ({mspp.__file__})")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/datasets/engine.nrrd")
