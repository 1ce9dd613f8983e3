"""The README's ``mspp serve`` numbers: frame latency and frames per second at 512x512 in a real
browser, and the screenshot of the page.

Starts ``mspp serve`` (the embedded dataset with ct-bone, or the volume given) on a free port
of 127.0.0.1 and Debian's headless ``chromium`` (:mod:`tests.browser`), loads the page, then
drags across the canvas as a hand would: 240 moves, 1/60 s apart plus DevTools' round trip.
Latency is measured in the page, from an input message to the first frame drawn that shows it
(the frame's header names the last input applied); fps is previews drawn per second while the
drag goes on; the still latency is from the button's release to the full PNG frame drawn.
A benchmark, not a test: ``.venv/bin/python tools/serve_timing.py [VOLUME] [-o PAGE.png]``.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
from importlib import resources
from pathlib import Path

import aiohttp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.browser import Chromium, Served, chromium_path

TOKEN = "timing-" + "0" * 24
SIZE = 512
DRAG_S = 4.0
RATE_HZ = 60


async def measure(served: Served, browser: Chromium, screenshot: Path | None) -> dict:
    async with aiohttp.ClientSession() as http:
        page = await browser.page(http)
        await page.goto(served.url)
        await page.wait_for("window.mspp.stills >= 1", timeout=120)
        box = await page.evaluate(
            "(() => { const r = document.getElementById('view').getBoundingClientRect();"
            " return {x: r.x, y: r.y, width: r.width, height: r.height}; })()"
        )
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        steps = round(DRAG_S * RATE_HZ)
        await page.evaluate("window.mspp.previewLatency.length = 0; window.mspp.times.length = 0")
        previews0 = await page.evaluate("window.mspp.previews")
        t0 = await page.evaluate("performance.now()")
        # a slow sweep right and back, one move every 1/RATE_HZ s
        await page.mouse("mousePressed", cx - 100, cy, buttons=1, button="left", clickCount=1)
        for k in range(1, steps + 1):
            x = cx - 100 + 200 * (k / steps)
            await page.mouse("mouseMoved", x, cy + 20 * ((k // 30) % 2), buttons=1, button="left")
            await asyncio.sleep(1 / RATE_HZ)
        t1 = await page.evaluate("performance.now()")
        previews = await page.evaluate("window.mspp.previews") - previews0
        stills0 = await page.evaluate("window.mspp.stills")
        await page.mouse("mouseReleased", cx + 100, cy, button="left", clickCount=1)
        await page.wait_for(f"window.mspp.stills > {stills0}", timeout=120)
        stats = await page.evaluate("window.mspp")
        if screenshot is not None:  # the canvas and the panel
            main = await page.evaluate(
                "(() => { const r = document.getElementById('panel').getBoundingClientRect();"
                " const s = document.getElementById('stage').getBoundingClientRect();"
                " return {x: 0, y: 0, width: r.right + 12, height: s.bottom + 12}; })()"
            )
            screenshot.write_bytes(await page.screenshot(main))
        await page.close()
    lat = stats["previewLatency"]
    return {
        "previews": previews,
        "drag_s": (t1 - t0) / 1e3,
        "fps": previews / ((t1 - t0) / 1e3),
        "latency_median": statistics.median(lat),
        "latency_p90": statistics.quantiles(lat, n=10)[-1] if len(lat) > 1 else lat[0],
        "still_latency": stats["stillLatency"][-1],
        "last_still": stats["last"],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("volume", nargs="?", default=None)
    p.add_argument("-o", "--screenshot", type=Path, default=None, help="write the page PNG")
    p.add_argument("serve_args", nargs=argparse.REMAINDER, help="more mspp serve options")
    a = p.parse_args()
    exe = chromium_path()
    if exe is None:
        sys.exit("chromium not installed (Debian: apt-get install chromium)")
    with resources.as_file(resources.files("mspp.data").joinpath("headsq_quarter.nrrd")) as d:
        volume = a.volume or str(d)
        extra = ["--tf", "ct-bone", "--up=-z"] if a.volume is None else []
        args = [volume, "--size", f"{SIZE}x{SIZE}", *extra, *a.serve_args]
        served = Served(args, TOKEN)
        try:
            with tempfile.TemporaryDirectory() as profile:
                browser = Chromium(exe, Path(profile))
                try:
                    r = asyncio.run(measure(served, browser, a.screenshot))
                finally:
                    browser.close()
        finally:
            served.stop()
    still = r["last_still"]
    print(f"mspp serve {' '.join(args[1:])}  ({Path(volume).name})")
    print(f"drag: {r['previews']} previews in {r['drag_s']:.1f} s = {r['fps']:.1f} fps")
    print(
        f"latency, mouse event to preview drawn: median {r['latency_median']:.0f} ms,"
        f" 90th percentile {r['latency_p90']:.0f} ms"
    )
    print(
        f"release to still frame drawn: {r['still_latency']:.0f} ms"
        f" (render {still['render_ms']:.0f} ms, encode {still['encode_ms']:.0f} ms)"
    )


if __name__ == "__main__":
    main()
