"""Time the per-frame slice geometry: the implementation in ``mspp.geometry`` against the one it
replaced (kept as the reference in ``tests/test_geometry.py``).

A benchmark, not a test: it prints milliseconds per call for Engine's box (extents
``(1, 1, 0.5)``), the default camera and light, groups of ``--per`` slices, for
``half_angle_stack``, ``view_aligned_stack`` and ``slab_hulls`` (the fused MSPP eye covers, and
the light covers with their 2.5-texel margin). Old and new run in alternating rounds; the table
gives the fastest round (the least disturbed by other load) and the median.

Usage: ``PYTHONPATH=src python tools/bench_geometry.py [--slices 512 2048] [--per 16]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

import test_geometry as ref  # noqa: E402  (the previous implementation)

from mspp import geometry  # noqa: E402
from mspp.scene import Camera, DirectionalLight  # noqa: E402


def _per_call(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e3


def _compare(old, new, rounds: int, budget_s: float = 0.02) -> tuple[list, list]:
    old(), new()  # warm up
    calls = max(1, int(budget_s / max(1e-6, _per_call(old, 1) / 1e3)))
    times_old, times_new = [], []
    for _ in range(rounds):
        times_old.append(_per_call(old, calls))
        times_new.append(_per_call(new, calls))
    return times_old, times_new


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--slices", type=int, nargs="+", default=[512, 2048])
    parser.add_argument("--per", type=int, default=16, help="slices per group (default 16)")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--light-size", type=int, default=512)
    args = parser.parse_args(argv)

    extents = np.array([1.0, 1.0, 0.5])
    camera = Camera()
    wv = camera.view_direction()
    wl = DirectionalLight().world_direction(camera)
    eye_vp = camera.projection_matrix(extents, 1.0) @ camera.view_matrix(extents)
    light_vp = geometry.light_matrix(wl, extents)
    margin = 5.0 / args.light_size

    head = f"{'function':<34} {'slices':>6} {'old ms':>8} {'new ms':>8} {'speed-up':>8}"
    print(head + "   median old/new")
    for n in args.slices:
        stack = geometry.half_angle_stack(wv, wl, extents, n)
        groups = [(s, min(s + args.per, n)) for s in range(0, n, args.per)]
        cases = [
            (
                "half_angle_stack",
                lambda n=n: ref._ref_half_angle_stack(wv, wl, extents, n),
                lambda n=n: geometry.half_angle_stack(wv, wl, extents, n),
            ),
            (
                "view_aligned_stack",
                lambda n=n: ref._ref_view_aligned_stack(wv, extents, n),
                lambda n=n: geometry.view_aligned_stack(wv, extents, n),
            ),
            (
                f"slab_hulls eye ({len(groups)} groups)",
                lambda s=stack, g=groups: ref._ref_slab_hulls(s, g, extents, eye_vp),
                lambda s=stack, g=groups: geometry.slab_hulls(s, g, extents, eye_vp),
            ),
            (
                f"slab_hulls light, margin {margin:.4f}",
                lambda s=stack, g=groups: ref._ref_slab_hulls(s, g, extents, light_vp, margin),
                lambda s=stack, g=groups: geometry.slab_hulls(s, g, extents, light_vp, margin),
            ),
        ]
        for name, old, new in cases:
            t_old, t_new = _compare(old, new, args.rounds)
            best_old, best_new = min(t_old), min(t_new)
            print(
                f"{name:<34} {n:>6} {best_old:>8.3f} {best_new:>8.3f} {best_old / best_new:>7.1f}x"
                f"   {statistics.median(t_old):.3f} / {statistics.median(t_new):.3f}"
            )


if __name__ == "__main__":
    main()
