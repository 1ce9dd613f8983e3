"""The README's frame times of the defaults: Engine at 512x512 on this machine, the default
(mspp-fused, auto slices, n and light size), its viewer drag frame (a quarter of the quality and
of the light buffer), MSPP, the old default (MSPP n = 4, 256 slices, light 512) and
half-angle; GPU ms (timer query), the least of 3 frames, the cases interleaved on one
renderer. A benchmark, not a test: ``.venv/bin/python tools/default_timings.py``."""

import sys

import mspp

vol = mspp.load(sys.argv[1] if len(sys.argv) > 1 else "../shared/datasets/engine.nrrd")
vol = vol.with_window(vol.suggested_window())
cases = {
    "default (mspp-fused, auto)": {},
    "preview of the default (quality 0.25, light 128)": dict(quality=0.25, light_size=128),
    "mspp (n=4 auto, slices auto)": dict(method="mspp"),
    "old default: mspp n=4, 256 slices, light 512": dict(
        method="mspp", slices=256, slices_per_pass=4, light_size=512
    ),
    "half-angle (slices auto)": dict(method="half-angle"),
}
times = {k: [] for k in cases}
info = {}
with mspp.Renderer(size=(512, 512)) as r:
    r.keep_frames = len(cases)
    for kw in cases.values():  # warm-up: programs and buffers
        r.render(vol, tf="engine", **kw)
    for _ in range(3):
        for k, kw in cases.items():
            r.render(vol, tf="engine", **kw)
            times[k].append(r.stats.gpu_ms)
            info[k] = (r.stats.method, r.stats.slices, r.stats.slices_per_pass, r.stats.light_size)
base = min(times["half-angle (slices auto)"])
for k in cases:
    t = min(times[k])
    print(f"| {k} | {info[k]} | {t:.0f} ms | {base / t:.2f}x half-angle |")
