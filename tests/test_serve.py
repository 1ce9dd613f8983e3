"""``mspp serve``: the session's rules without a network; the server on 127.0.0.1 refusing a
wrong or missing token, other hosts and other sites; many clients, a client that reads nothing
and one that drops its connection mid-stream, none disturbing the others; and Debian's
headless ``chromium`` (driven through its DevTools protocol, :mod:`tests.browser`) loading the
page, dragging, and receiving frames that change as the camera turns.

The server runs as ``mspp serve`` in a subprocess on a free port, at 256x256 so that a still
frame renders in a fraction of a second on llvmpipe. The browser tests skip, saying why, only
when no chromium is installed (``./do`` installs Debian's).
"""

from __future__ import annotations

import asyncio
import base64
import io
import json
import os
import socket
import struct
import subprocess
import sys
import time
from contextlib import ExitStack
from importlib import resources

import aiohttp
import numpy as np
import pytest
from PIL import Image

from mspp.renderer import Renderer
from mspp.scene import Camera, DirectionalLight, Illumination, RenderSettings, TransferFunction
from mspp.arrays import as_volume
from mspp.serve import server as srv
from mspp.serve.session import CONTROLS, INTERACTIVE_RATIO, WHEEL_SETTLE_S, Session
from mspp.viewer.state import ViewerState

from .browser import Chromium, Served, chromium_path

TOKEN = "test-token-0123456789abcdef"
SIZE = (256, 256)
MAX_CLIENTS = 10


# -- the session, without a network ------------------------------------------------------------


@pytest.fixture
def session():
    data = np.zeros((8, 8, 8), np.float32)
    data[2:6, 2:6, 2:6] = 1.0
    state = ViewerState(
        frames=[as_volume(data)],
        tf=TransferFunction.preset("ct-bone"),
        camera=Camera(),
        light=DirectionalLight(),
        illumination=Illumination(),
        settings=RenderSettings(),
    )
    return Session(state, (200, 100))


def test_drag_previews_then_still(session):
    """A drag gives reduced JPEG previews of the latest state only, its end a full PNG."""
    first = session.next_job(0.0)
    assert (first.format, first.size) == ("png", (200, 100))
    assert session.next_job(0.0) is None  # nothing new
    session.handle({"type": "pointer_down", "x": 10, "y": 10, "button": 0, "seq": 1}, 0.0)
    assert session.next_job(0.0) is None  # a press alone changes nothing
    az = session.state.camera.azimuth
    for k in range(2, 12):  # ten moves while the page waits: one frame, the last state
        session.handle({"type": "pointer_move", "x": 10 + 5 * k, "y": 10, "seq": k}, 0.0)
    job = session.next_job(0.0)
    assert job.preview and job.format == "jpeg" and job.seq == 11
    assert job.size == (round(200 * INTERACTIVE_RATIO), round(100 * INTERACTIVE_RATIO))
    assert job.kwargs["camera"].azimuth != az
    assert session.next_job(0.0) is None
    session.handle({"type": "pointer_up", "seq": 12}, 0.0)
    still = session.next_job(0.0)
    assert not still.preview and still.size == (200, 100) and still.seq == 12
    assert still.kwargs["camera"] == job.kwargs["camera"]


def test_drag_previews_draw_the_coarse_level_on_their_own_renderer(gl):
    """With a pyramid level (``mspp serve`` of a store that has one), a drag's previews draw
    it, on a renderer of their own on the render thread's context; stills the full volume."""
    from mspp.serve.worker import RenderWorker

    full = np.zeros((16, 16, 16), np.float32)
    full[4:12, 4:12, 4:12] = 1.0
    coarse = full.reshape(8, 2, 8, 2, 8, 2).mean(axis=(1, 3, 5))
    state = ViewerState(
        frames=[as_volume(full)],
        previews=[as_volume(coarse, spacing=(2.0, 2.0, 2.0))],
        tf=TransferFunction.preset("ct-bone"),
        camera=Camera(),
        light=DirectionalLight(),
        illumination=Illumination(),
        settings=RenderSettings(slices=16, light_size=32),
    )
    session = Session(state, (40, 40))
    still = session.next_job(0.0)
    session.handle({"type": "pointer_down", "x": 10, "y": 10, "button": 0, "seq": 1}, 0.0)
    session.handle({"type": "pointer_move", "x": 30, "y": 10, "seq": 2}, 0.0)
    drag = session.next_job(0.0)
    assert (still.coarse, drag.coarse) == (False, True)
    assert still.volume.dims == (16, 16, 16) and drag.volume.dims == (8, 8, 8)
    assert state.levels_drawn == {"coarse": 1, "full": 1}
    worker = RenderWorker((40, 40), state.settings)
    try:
        images = [worker.render_now(job) for job in (still, drag, still)]
        assert worker.coarse_renderer is not None
        assert worker.renderer.stats.slices == 16  # the full volume stayed on its renderer
        with Renderer(size=drag.size, ctx=gl, settings=state.settings) as r:
            ref = r.render(drag.volume, **drag.kwargs)
        np.testing.assert_array_equal(images[1], ref)
        np.testing.assert_array_equal(images[0], images[2])
    finally:
        worker.close()
    gl.__enter__()


def test_wheel_settles_into_a_still_frame(session):
    session.next_job(0.0)
    d = session.state.camera.resolved_distance(session.state.volume.extents)
    session.handle({"type": "wheel", "dy": -100}, 1.0)
    assert session.state.camera.resolved_distance(session.state.volume.extents) < d
    assert session.next_job(1.0).preview
    assert session.settles_in(1.0) == pytest.approx(WHEEL_SETTLE_S)
    assert session.next_job(1.0 + WHEEL_SETTLE_S / 2) is None
    assert not session.next_job(1.0 + WHEEL_SETTLE_S).preview


def test_shift_drag_moves_the_light_right_drag_pans(session):
    light, camera = session.state.light, session.state.camera
    session.handle({"type": "pointer_down", "x": 0, "y": 0, "button": 0, "shift": True}, 0)
    session.handle({"type": "pointer_move", "x": 30, "y": 0}, 0)
    assert session.state.light != light and session.state.camera == camera
    session.handle({"type": "pointer_up"}, 0)
    session.handle({"type": "pointer_down", "x": 0, "y": 0, "button": 2}, 0)
    session.handle({"type": "pointer_move", "x": 30, "y": 0}, 0)
    assert session.state.camera.target != camera.target
    session.handle({"type": "key", "key": "r"}, 0)
    assert session.state.camera == session.state.home


def test_set_controls(session):
    reply = session.handle({"type": "set", "name": "tf", "value": "viridis"}, 0)
    assert reply["type"] == "state" and reply["values"]["tf"] == "viridis"
    reply = session.handle({"type": "set", "name": "window", "value": [0.25, 0.75]}, 0)
    assert reply["values"]["window"] == [0.25, 0.75]
    reply = session.handle({"type": "set", "name": "shadows", "value": False}, 0)
    assert reply["values"]["shadows"] is False
    reply = session.handle({"type": "set", "name": "light_direction", "value": [0, 1, 0]}, 0)
    assert reply["values"]["light_direction"] == [0, 1, 0]
    assert reply["values"]["light_volume"] is False  # the light follows the view (the default)
    reply = session.handle({"type": "set", "name": "light_volume", "value": True}, 0)
    assert reply["values"]["light_volume"] is True and session.state.settings.light_volume
    assert session.next_job(0.0).kwargs["light_volume"] is True
    controls = session.describe()["controls"]
    assert [c["name"] for c in controls] == list(CONTROLS)
    assert next(c for c in controls if c["name"] == "light_volume")["kind"] == "bool"


@pytest.mark.parametrize(
    "msg",
    [
        {"type": "set", "name": "tf", "value": "/etc/passwd"},  # no files from a page
        {"type": "set", "name": "tf", "value": "x.json"},
        {"type": "set", "name": "tf", "value": {"opacity": [[0, 0], [1, 1]]}},
        {"type": "set", "name": "crop", "value": [0, 1, 0, 1, 0, 1]},  # not a page's control
        {"type": "set", "name": "method", "value": "nope"},
        {"type": "set", "name": "window", "value": "/etc"},
        {"type": "set", "name": "light_direction", "value": [0, 0, 0]},
        {"type": "pointer_move", "x": "1", "y": 2},
        {"type": "pointer_down", "x": 1e300, "y": 2},
        {"type": "pointer_down", "x": True, "y": 2},
        {"type": "pointer_down", "x": 1, "y": 2, "button": 7},
        {"type": "explode"},
        ["not", "an", "object"],
    ],
)
def test_refused_messages_change_nothing(session, msg):
    before = session.values(), session.state.camera, session.version
    reply = session.handle(msg, 0)
    assert reply["type"] == "error", reply
    assert (session.values(), session.state.camera, session.version) == before


def test_hosts():
    assert all(map(srv.is_loopback, ["127.0.0.1", "127.0.0.2", "::1", "localhost"]))
    assert not any(map(srv.is_loopback, ["0.0.0.0", "::", "10.0.0.1", "example.org"]))
    assert srv.parse_host("[::1]") == "::1"
    for bad in ("", "a b", "http://x", "host:80", "a..b"):
        with pytest.raises(srv.InputError):
            srv.parse_host(bad)


def test_frame_message_round_trip():
    msg = srv.frame_message({"id": 3}, b"\x89PNG")
    (n,) = struct.unpack(">I", msg[:4])
    assert json.loads(msg[4 : 4 + n]) == {"id": 3} and msg[4 + n :] == b"\x89PNG"


# -- the command's bad input -----------------------------------------------------------------


def mspp(*args, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mspp.cli", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def volume_path():
    from mspp.data import default_path

    with resources.as_file(default_path()) as p:
        yield str(p)


def test_bad_input_is_one_line(volume_path, tmp_path):
    taken = socket.create_server(("127.0.0.1", 0))
    port = taken.getsockname()[1]
    cases = {
        "input not found": ["serve", str(tmp_path / "missing.nrrd")],
        f"cannot listen on 127.0.0.1:{port}": ["serve", volume_path, "--port", str(port)],
        "cannot listen on no-such-host.invalid": [
            "serve",
            volume_path,
            "--host",
            "no-such-host.invalid",
            "--port",
            "0",
        ],
        "--host must be": ["serve", volume_path, "--host", "http://0.0.0.0"],
        "--token must be at least": ["serve", volume_path, "--token", "short"],
        "--port must be in": ["serve", volume_path, "--port", "70000"],
    }
    with taken:
        for expect, args in cases.items():
            r = mspp(*args)
            assert r.returncode == 2, (args, r.stderr)
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("mspp: error:"), r.stderr
            assert expect in lines[0], lines[0]


# -- the server --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def served(volume_path):
    s = Served(
        [
            volume_path,
            "--size",
            f"{SIZE[0]}x{SIZE[1]}",
            "--tf",
            "ct-bone",
            "--up=-z",
            "--max-clients",
            str(MAX_CLIENTS),
        ],
        TOKEN,
    )
    yield s
    assert s.stop() == 0, s.proc.stderr.read()
    assert "Traceback" not in s.proc.stderr.read()


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 240))


def test_a_new_token_is_printed(volume_path):
    """Without --token the server makes one (as Jupyter does) and prints it in the URL."""
    s = Served([volume_path, "--size", "32x32"], None)
    try:
        token = s.url.split("?token=")[1]
        assert len(token) >= 40 and token != TOKEN

        async def check():
            async with aiohttp.ClientSession() as http:
                async with http.get(s.url) as r:
                    assert r.status == 200
                async with http.get(s.base + "/") as r:
                    assert r.status == 403

        run(check())
    finally:
        assert s.stop() == 0


def test_page_and_socket_need_the_token(served):
    async def check():
        async with aiohttp.ClientSession() as http:
            for query in ("", "?token=", "?token=wrong", f"?token={TOKEN[:-1]}"):
                async with http.get(served.base + "/" + query) as r:
                    assert r.status == 403 and "token" in await r.text()
                    assert r.headers.get("Connection", "").lower() == "close"
                for token in (None, "", "wrong"):
                    with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                        await http.ws_connect(served.ws_url(token))
                    assert e.value.status == 403
            async with http.get(served.url) as r:
                assert r.status == 200 and "mspp.js" in await r.text()
                assert "default-src 'none'" in r.headers["Content-Security-Policy"]
                assert r.headers["Referrer-Policy"] == "no-referrer"
            async with http.get(served.base + "/mspp.js") as r:
                assert r.status == 200 and r.content_type == "text/javascript"
            async with http.get(served.base + "/../etc/passwd") as r:
                assert r.status == 404
            # another site's page (cross-site websocket hijacking), another host name (DNS
            # rebinding): refused even with the token
            elsewhere = ({"Origin": "http://evil.example"}, {"Host": f"evil.example:{served.port}"})
            for headers in elsewhere:
                with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                    await http.ws_connect(served.ws_url(TOKEN), headers=headers)
                assert e.value.status == 403
            async with http.get(served.url, headers={"Host": "evil.example"}) as r:
                assert r.status == 403

    run(check())


def test_the_server_answers_while_a_frame_renders(served):
    """Renders run on the render thread: a request made while a page's first frame renders
    is answered before the render ends."""

    async def check():
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(served.ws_url(TOKEN)) as ws:
                assert (await ws.receive_json(timeout=60))["type"] == "hello"
                t0 = time.perf_counter()
                async with http.get(served.base + "/mspp.js") as r:
                    assert r.status == 200
                answered_ms = (time.perf_counter() - t0) * 1e3
                ((header, _),) = await frames_until(ws, lambda h: True)
                assert answered_ms < header["render_ms"], (answered_ms, header)

    run(check())


async def frames_until(ws, done, timeout=120.0):
    """Read a client's messages, acknowledging each frame, until ``done(header)``; the frames'
    headers and images."""
    got = []
    deadline = time.monotonic() + timeout
    while True:
        msg = await ws.receive(timeout=max(0.1, deadline - time.monotonic()))
        if msg.type != aiohttp.WSMsgType.BINARY:
            assert msg.type == aiohttp.WSMsgType.TEXT, msg
            continue
        (n,) = struct.unpack(">I", msg.data[:4])
        header = json.loads(msg.data[4 : 4 + n])
        got.append((header, msg.data[4 + n :]))
        await ws.send_json({"type": "ack", "id": header["id"]})
        if done(header):
            return got


async def drag_client(http, served, k: int):
    """Connect, take the first frame, drag right, take frames until the still one."""
    async with http.ws_connect(served.ws_url(TOKEN)) as ws:
        hello = await ws.receive_json(timeout=60)
        assert hello["type"] == "hello" and (hello["width"], hello["height"]) == SIZE
        ((first, image),) = await frames_until(ws, lambda h: True)
        assert first["mime"] == "image/png" and not first["preview"]
        assert Image.open(io.BytesIO(image)).size == SIZE
        await ws.send_json({"type": "pointer_down", "x": 100, "y": 100, "button": 0, "seq": 1})
        for s in range(2, 22):
            await ws.send_json({"type": "pointer_move", "x": 100 + 3 * s, "y": 100 + k, "seq": s})
            await asyncio.sleep(0.01)
        await ws.send_json({"type": "pointer_up", "seq": 22})
        frames = await frames_until(ws, lambda h: h["seq"] == 22 and not h["preview"])
        return first, frames


def raw_websocket(port: int) -> socket.socket:
    """A websocket opened by hand (token included) whose owner reads nothing."""
    sock = socket.create_connection(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET /ws?token={TOKEN} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
            f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def raw_send(sock: socket.socket, msg: dict) -> None:
    """One masked text frame (as a client must send it)."""
    data = json.dumps(msg).encode()
    mask = os.urandom(4)
    assert len(data) < 126
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
    sock.sendall(bytes([0x81, 0x80 | len(data)]) + mask + body)


def test_many_clients_a_stalled_one_and_a_dropped_one(served):
    """Eight pages drag at once beside one that reads nothing and one that drops its
    connection mid-stream: each of the eight sees its own camera turn, the server's memory stays
    bounded, a page beyond --max-clients is refused, and the server serves on."""

    async def check():
        rss0 = served.rss_kib()
        with ExitStack() as stack:
            stalled = stack.enter_context(raw_websocket(served.port))
            dropped = raw_websocket(served.port)
            for s in range(1, 200):  # a long drag whose frames it never reads
                raw_send(stalled, {"type": "pointer_down", "x": 0, "y": 0, "seq": 1})
                raw_send(stalled, {"type": "pointer_move", "x": s, "y": 0, "seq": s})
            raw_send(dropped, {"type": "pointer_down", "x": 0, "y": 0, "seq": 1})
            raw_send(dropped, {"type": "pointer_move", "x": 50, "y": 0, "seq": 2})
            async with aiohttp.ClientSession() as http:
                tasks = [asyncio.create_task(drag_client(http, served, k)) for k in range(8)]
                await asyncio.sleep(0.5)
                # mid-stream: a reset, not a close handshake
                dropped.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                dropped.close()
                results = await asyncio.gather(*tasks)
                for first, frames in results:
                    last = frames[-1][0]
                    assert last["azimuth"] != first["azimuth"], (first, last)
                    assert all(h["id"] == first["id"] + 1 + i for i, (h, _) in enumerate(frames))
                    image = np.asarray(Image.open(io.BytesIO(frames[-1][1])))
                    assert image.shape == (SIZE[1], SIZE[0], 3)
                # the stalled page and nine more connected: the eleventh is refused
                pages = [
                    await http.ws_connect(served.ws_url(TOKEN)) for _ in range(MAX_CLIENTS - 1)
                ]
                with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                    await http.ws_connect(served.ws_url(TOKEN))
                assert e.value.status == 503
                for ws in pages:
                    assert (await ws.receive_json(timeout=60))["type"] == "hello"
                    await ws.close()
            # the stalled client was sent at most MAX_IN_FLIGHT frames and the hello
            stalled.settimeout(2.0)
            received = b""
            try:
                while chunk := stalled.recv(1 << 20):
                    received += chunk
            except TimeoutError:
                pass
            assert received.count(b"image/") <= srv.MAX_IN_FLIGHT, received.count(b"image/")
        growth = served.rss_kib() - rss0
        assert growth < 200 * 1024, f"server RSS grew {growth} KiB"
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(served.ws_url(TOKEN)) as ws:
                await frames_until(ws, lambda h: True, timeout=60)

    run(check())


# -- a real browser ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def chromium(tmp_path_factory):
    exe = chromium_path()
    if exe is None:
        pytest.skip("chromium not installed (Debian: apt-get install chromium; ./do installs it)")
    browser = Chromium(exe, tmp_path_factory.mktemp("chromium-profile"))
    yield browser
    browser.close()


def canvas_image(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def test_browser_drag_turns_the_camera(served, chromium):
    """Chromium loads the page, draws the first frame, a drag streams JPEG previews and ends
    in a PNG still frame of the turned camera; a transfer-function change redraws; a page
    without the token is refused."""

    async def check():
        async with aiohttp.ClientSession() as http:
            page = await chromium.page(http)
            await page.goto(served.url)
            assert await page.evaluate("location.search") == ""  # the token left the bar
            await page.wait_for("window.mspp.stills >= 1")
            first = await page.evaluate("window.mspp.last")
            box = await page.evaluate(
                "(() => { const r = document.getElementById('view').getBoundingClientRect();"
                " return {x: r.x, y: r.y, width: r.width, height: r.height}; })()"
            )
            assert (box["width"], box["height"]) == SIZE
            before = canvas_image(await page.screenshot(box))
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            await page.drag((cx - 60, cy), (cx + 60, cy), steps=24, interval=0.02)
            await page.wait_for("window.mspp.stills >= 2 && !window.mspp.last.preview")
            stats = await page.evaluate("window.mspp")
            last = stats["last"]
            assert last["azimuth"] != first["azimuth"]
            assert stats["previews"] >= 1 and stats["previewLatency"], stats
            assert stats["errors"] == [] and not stats["closed"]
            after = canvas_image(await page.screenshot(box))
            assert np.abs(after - before).mean() > 2.0, "the frame did not change"

            await page.evaluate(
                "(() => { const s = document.getElementById('c-tf'); s.value = 'viridis';"
                " s.dispatchEvent(new Event('change')); })()"
            )
            v = last["version"]
            await page.wait_for(f"window.mspp.last.version > {v} && !window.mspp.last.preview")
            tinted = canvas_image(await page.screenshot(box))
            assert np.abs(tinted - after).mean() > 2.0, "the transfer function did not apply"
            await page.goto(served.base + "/?token=wrong")
            assert "wrong or missing token" in await page.evaluate("document.body.innerText")
            await page.close()

    run(check())
