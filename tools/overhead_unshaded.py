"""How much of a ``--table overhead`` frame on llvmpipe is llvmpipe shading fragments (a
benchmark, not a test; the images it draws are wrong on purpose).

    .venv/bin/python tools/overhead_unshaded.py [--frames 32] [DATASET]

The same cases, size and orbit as ``mspp bench --table overhead`` (Engine, 512 slices, 8x8
image, 8x8 light buffer, ``LP_NUM_THREADS=0`` unless the environment sets it), each rendered
by two renderers in the same process, frame by frame in turn with the raw moderngl floor:
one as is, one whose volume passes' fragment shaders (eye, light, attenuation, blur, the
fused walks) have an empty ``main`` (``discard``), so llvmpipe still sets up, bins and
rasterises every triangle and runs every state change and clear, and the plan and its GL
calls are the same, but it shades no fragment. With ``LP_NUM_THREADS=0`` llvmpipe shades in
the calling thread, so the difference is the CPU time it spends shading; a GPU does that
work on its own cores. The unshaded renderer's executor does not check that a pass binds
what its program reads (the empty programs read nothing).
"""

from __future__ import annotations

import argparse
import re
import statistics
import time
from pathlib import Path

from mspp.bench.cases import OVERHEAD_TABLE
from mspp.bench.cli import _scene
from mspp.bench.overhead import FLOOR_PASSES, RawFloor, check_threading, prefer_single_thread
from mspp.bench.runner import RunOptions, orbit, render_case
from mspp.cli import build_parser
from mspp.gpu.executor import Executor
from mspp.renderer import Renderer

UNSHADED = ("eye.frag", "light.frag", "attenuate.frag", "blur.frag", "fused_eye.frag",
            "fused_light.frag")  # fmt: skip
_MAIN = re.compile(r"\nvoid main\(\) \{\n.*\n\}\n", re.DOTALL)


class _Unshaded:
    """A shader library whose :data:`UNSHADED` fragment shaders discard every fragment."""

    def __init__(self, library):
        self.library = library

    def compose(self, name: str, **defines) -> str:
        src = self.library.compose(name, **defines)
        if name in UNSHADED:
            src, n = _MAIN.subn("\nvoid main() {\n    discard;\n}\n", src)
            assert n == 1, name
        return src

    def __getattr__(self, name):
        return getattr(self.library, name)


class _UncheckedExecutor(Executor):
    def _check_pass(self, p, built, frame_units) -> None:
        pass


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset", nargs="?", default="../shared/datasets/engine.nrrd")
    p.add_argument("--frames", type=int, default=32)
    args = p.parse_args()
    scene, _ = _scene(build_parser().parse_args(["bench"]), Path(args.dataset))
    opts = RunOptions(size=(8, 8), light_size=8)
    views = orbit(scene.camera, args.frames)
    before = prefer_single_thread()  # before the first context (llvmpipe reads it once)
    shaded, unshaded = Renderer(size=opts.size), Renderer(size=opts.size)
    print(check_threading(shaded.ctx, before).describe())
    unshaded.executor.__class__ = _UncheckedExecutor
    unshaded.executor.shaders = _Unshaded(unshaded.executor.shaders)
    floor = RawFloor(shaded.ctx, opts.size)
    cases = OVERHEAD_TABLE.cases
    times: dict = {(c.label, k): [] for c in cases for k in (0, 1)}
    passes, floor_us = {}, []
    for i in range(2 + args.frames):
        for c in cases:
            for k, r in enumerate((shaded, unshaded)):
                t0 = time.perf_counter()
                render_case(r, scene, c, 512, views[i % len(views)], opts)
                if i >= 2:
                    times[c.label, k].append((time.perf_counter() - t0) * 1e3)
                passes[c.label] = r.stats.passes
        us = floor.frame()
        if i >= 2:
            floor_us.append(us / FLOOR_PASSES)
    f = statistics.median(floor_us)
    print(f"raw moderngl floor {f:.2f} us a pass (median of {args.frames})")
    print("case              passes  shaded ms  x floor  unshaded ms  x floor  shading ms")
    for c in cases:
        a, b = (statistics.median(times[c.label, k]) for k in (0, 1))
        n = passes[c.label]
        name = c.method + (f" n={c.slices_per_pass}" if c.slices_per_pass > 1 else "")
        print(
            f"{name:<17} {n:>6} {a:>10.2f} {a * 1e3 / n / f:>8.2f} {b:>12.2f}"
            f" {b * 1e3 / n / f:>8.2f} {a - b:>11.2f}"
        )
    fused = [c.label for c in cases if c.method == "mspp-fused"]
    va = [c.label for c in cases if c.method == "view-aligned"]
    if fused and va:
        for k, what in ((0, "shaded"), (1, "unshaded")):
            ratio = statistics.median(times[fused[0], k]) / statistics.median(times[va[0], k])
            print(f"fused / view-aligned frame, {what}: {ratio:.2f}")
    floor.release()
    shaded.release()
    unshaded.release()


if __name__ == "__main__":
    main()
