"""``mspp serve`` in a subprocess, and a headless Chromium driven through its DevTools
protocol, for the ``mspp serve`` tests and ``tools/serve_timing.py``: Debian's ``chromium``
(``./do`` installs it), spoken to over a websocket with aiohttp's client, so the tests need no
other package and no downloaded browser.

Only what the tests use: open a page, evaluate JavaScript, dispatch mouse events, take a
screenshot.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import aiohttp

# Without these Chromium stalls on connections a closed network refuses (updates, sync, QUIC).
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--remote-debugging-port=0",
    "--remote-allow-origins=*",
)


class Served:
    """``mspp serve ARGS --port 0 --token TOKEN`` in a subprocess, once it listens on a free
    port of 127.0.0.1 (``url``: the page with the token; ``token`` None: the server makes
    one)."""

    def __init__(self, args: list[str], token: str | None, timeout: float = 120.0):
        given = [] if token is None else ["--token", token]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mspp.cli", "serve", *args, "--port", "0", *given],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines: queue.Queue = queue.Queue()
        reader = threading.Thread(target=lambda: [lines.put(x) for x in self.proc.stdout])
        reader.daemon = True
        reader.start()
        deadline = time.monotonic() + timeout
        self.url = ""
        while not self.url:
            try:
                line = lines.get(timeout=0.2).strip()
            except queue.Empty:
                if self.proc.poll() is None and time.monotonic() < deadline:
                    continue
                self.stop()
                raise RuntimeError(f"mspp serve did not start: {self.proc.stderr.read()}") from None
            if line.startswith("http://"):
                self.url = line
        self.base = self.url.split("/?")[0]
        self.port = int(self.base.rsplit(":", 1)[1])

    def ws_url(self, token: str | None) -> str:
        """The socket's URL with ``token`` (None: without one)."""
        return f"ws://127.0.0.1:{self.port}/ws" + ("" if token is None else f"?token={token}")

    def rss_kib(self) -> int:
        """The server's resident memory."""
        status = Path(f"/proc/{self.proc.pid}/status").read_text()
        return int(status.split("VmRSS:")[1].split()[0])

    def stop(self) -> int:
        """SIGTERM (a clean stop), and the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def chromium_path() -> str | None:
    """Debian's chromium, else a chromium or chrome on PATH (None: none installed)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        exe = shutil.which(name)
        if exe is not None:
            return exe
    return None


class Chromium:
    """A headless browser with a fresh profile in ``profile`` (a folder of its own)."""

    def __init__(self, exe: str, profile: Path, window: tuple[int, int] = (1000, 720)):
        profile.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={profile}", f"--window-size={window[0]},{window[1]}"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 60
        while not port_file.exists() or not port_file.read_text().strip():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"chromium did not start (exit status {self.proc.poll()})")
            time.sleep(0.1)
        self.port = int(port_file.read_text().split()[0])

    async def page(self, session: aiohttp.ClientSession) -> Page:
        """A new tab (``about:blank``)."""
        async with session.put(f"http://127.0.0.1:{self.port}/json/new?about:blank") as r:
            info = await r.json()
        ws = await session.ws_connect(info["webSocketDebuggerUrl"], max_msg_size=0)
        page = Page(ws)
        await page.send("Page.enable")
        await page.send("Runtime.enable")
        return page

    def close(self) -> None:
        """End the browser."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Page:
    """One tab's DevTools session."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse):
        self.ws = ws
        self._ids = itertools.count(1)
        self._waiting: dict[int, asyncio.Future] = {}
        self.events: list[dict] = []
        self._reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        async for msg in self.ws:
            if msg.type != aiohttp.WSMsgType.TEXT:
                break
            data = json.loads(msg.data)
            future = self._waiting.pop(data.get("id"), None)
            if future is None:
                self.events.append(data)
            elif "error" in data:
                future.set_exception(RuntimeError(f"DevTools: {data['error']}"))
            else:
                future.set_result(data.get("result", {}))

    async def send(self, method: str, **params) -> dict:
        """Call a DevTools method; its result."""
        n = next(self._ids)
        future = asyncio.get_running_loop().create_future()
        self._waiting[n] = future
        await self.ws.send_str(json.dumps({"id": n, "method": method, "params": params}))
        return await asyncio.wait_for(future, 60)

    async def evaluate(self, expression: str):
        """The value of a JavaScript expression (awaited when it is a promise)."""
        r = await self.send(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True
        )
        if "exceptionDetails" in r:
            raise RuntimeError(f"JavaScript: {r['exceptionDetails']}")
        return r["result"].get("value")

    async def wait_for(self, expression: str, timeout: float = 60.0):
        """Poll ``expression`` until it is truthy; its value (TimeoutError after
        ``timeout``)."""
        deadline = time.monotonic() + timeout
        while True:
            value = await self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"waited {timeout:g} s for {expression}")
            await asyncio.sleep(0.05)

    async def goto(self, url: str) -> None:
        """Load ``url`` and wait for its load event."""
        self.events.clear()
        await self.send("Page.navigate", url=url)
        deadline = time.monotonic() + 60
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not load")
            await asyncio.sleep(0.05)

    async def mouse(self, kind: str, x: float, y: float, buttons: int = 0, **extra) -> None:
        """One mouse event (``mousePressed``, ``mouseMoved``, ``mouseReleased``,
        ``mouseWheel``) at page coordinates."""
        await self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, buttons=buttons, **extra)

    async def drag(
        self,
        start: tuple[float, float],
        end: tuple[float, float],
        steps: int,
        interval: float = 0.0,
    ) -> None:
        """A left-button drag from ``start`` to ``end`` in ``steps`` moves, ``interval``
        seconds apart."""
        (x0, y0), (x1, y1) = start, end
        await self.mouse("mousePressed", x0, y0, buttons=1, button="left", clickCount=1)
        for k in range(1, steps + 1):
            t = k / steps
            await self.mouse(
                "mouseMoved", x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, buttons=1, button="left"
            )
            if interval:
                await asyncio.sleep(interval)
        await self.mouse("mouseReleased", x1, y1, button="left", clickCount=1)

    async def screenshot(self, clip: dict | None = None) -> bytes:
        """A PNG of the page (or of ``clip``: x, y, width, height in page pixels)."""
        import base64

        params: dict = {"format": "png"}
        if clip is not None:
            params["clip"] = {**clip, "scale": 1}
        r = await self.send("Page.captureScreenshot", **params)
        return base64.b64decode(r["data"])

    async def close(self) -> None:
        """Close the DevTools connection."""
        self._reader.cancel()
        await self.ws.close()
