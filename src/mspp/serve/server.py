"""The ``mspp serve`` web server (aiohttp): the page, its token, the websocket, the frame loop.

Routes: ``/`` the page (with the token), ``/mspp.js`` and ``/style.css`` its script and style
(no secrets; served to anyone who can reach the port), ``/ws`` the websocket (with the token).
Nothing a client sends names a file: the server reads only the volumes it was started with.

Security, as Jupyter's server does it: a token (:func:`secrets.token_urlsafe`, printed in the
URL at start, or ``--token``) is required on the page and on the socket, compared with
:func:`hmac.compare_digest`; the server binds 127.0.0.1 unless told otherwise, and then refuses
requests whose ``Host`` is not a loopback name (DNS rebinding); a websocket whose ``Origin`` is
another site is refused (cross-site websocket hijacking). A refused request gets 403 and its
connection is closed. The access log is off, so the token is written nowhere but the console.

Frames: each client's frame loop asks its :class:`~.session.Session` for the frame it is owed,
has the :class:`~.worker.RenderWorker` render it and sends it as one binary message: a 4-byte
big-endian header length, the JSON header (``id``, ``mime``, size, ``preview``, the ``seq`` of
the last input it shows, timings, the camera's angles), the image. The page acknowledges each
frame it has drawn; a client with :data:`MAX_IN_FLIGHT` frames unacknowledged is sent nothing
more until it catches up, and the states it missed meanwhile are never rendered (latest wins,
as jupyter_rfb's ``max_buffered_frames``), so a slow client costs a bounded amount of memory
and no render time, and a client that stops reading is dropped after :data:`SEND_TIMEOUT_S`.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import secrets
import signal
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

from aiohttp import WSMsgType, web
from yarl import URL

from ..errors import InputError, MsppError
from ..viewer.state import ViewerState
from .session import Session
from .worker import RenderWorker

MAX_IN_FLIGHT = 2
"""Frames sent to a client and not yet acknowledged, at most (jupyter_rfb's default)."""
SEND_TIMEOUT_S = 10.0
"""A client whose socket takes no data for this long is disconnected."""
MAX_MESSAGE_BYTES = 64 * 1024
"""The largest message a page may send (its messages are a few hundred bytes)."""
DEFAULT_MAX_CLIENTS = 16

STATIC = {
    "mspp.js": "text/javascript",
    "style.css": "text/css",
}
HEADERS = {
    # the page's own script, style and socket only; frames are drawn from blobs
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self';"
    " img-src 'self' blob: data:; connect-src 'self'; base-uri 'none'; form-action 'none';"
    " frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",  # the page's URL holds the token
    "Cache-Control": "no-store",
}


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or a name) is this machine's loopback interface only."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def parse_host(text: str) -> str:
    """A ``--host`` value: an IPv4 / IPv6 address or a host name (not empty, no port, no
    scheme)."""
    host = text.strip()
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        return str(ipaddress.ip_address(host))
    except ValueError:
        pass
    labels = host.rstrip(".").split(".")
    if not host or not all(
        label and len(label) <= 63 and label.replace("-", "").isalnum() and label.isascii()
        for label in labels
    ):
        raise InputError(f"--host must be an IP address or a host name, got {text!r}")
    return host


def new_token() -> str:
    """A fresh random token (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def frame_message(header: dict, data: bytes) -> bytes:
    """One binary frame message: header length (4 bytes, big-endian), JSON header, image."""
    head = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack(">I", len(head)) + head + data


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number a page may send")


@dataclass(eq=False)
class Client:
    """One connected page: its socket, its session and its frame accounting."""

    ws: web.WebSocketResponse
    session: Session
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    sent: int = 0  # the id of the last frame sent
    acked: int = 0  # the id of the last frame the page drew

    async def send(self, payload: bytes | dict) -> None:
        """Send a frame or a JSON message, or give up on a client that takes nothing."""
        if isinstance(payload, dict):
            coro = self.ws.send_str(json.dumps(payload))
        else:
            coro = self.ws.send_bytes(payload)
        await asyncio.wait_for(coro, SEND_TIMEOUT_S)


class Server:
    """The application: the page and the websocket, for the state the server was started
    with.

    Parameters
    ----------
    state : ViewerState
        The scene every new session starts from.
    size : (W, H)
        The frame size.
    worker : RenderWorker
        Renders the frames.
    token : str
        The token a page and a socket must carry (``?token=``).
    loopback : bool
        The server listens on a loopback interface only: refuse other ``Host`` names.
    max_clients : int
        Connected pages at most; more are refused (503).
    """

    def __init__(
        self,
        state: ViewerState,
        size: tuple[int, int],
        worker: RenderWorker,
        token: str,
        *,
        loopback: bool = True,
        max_clients: int = DEFAULT_MAX_CLIENTS,
    ):
        if not token:
            raise InputError("the server needs a token")
        self.state = state
        self.size = size
        self.worker = worker
        self._token = token.encode()
        self.loopback = loopback
        self.max_clients = max_clients
        self.clients: set[Client] = set()
        pkg = resources.files(__package__).joinpath("static")
        self.page_html = pkg.joinpath("index.html").read_bytes()
        self.static = {name: pkg.joinpath(name).read_bytes() for name in STATIC}

    def app(self) -> web.Application:
        """The aiohttp application."""
        app = web.Application(middlewares=[_headers])
        app.router.add_get("/", self.page)
        app.router.add_get("/ws", self.websocket)
        for name in STATIC:
            app.router.add_get(f"/{name}", self.asset)
        return app

    # -- who may connect -------------------------------------------------------------------

    def refusal(self, request: web.Request) -> web.Response | None:
        """A 403 for a request without the token, for another ``Host`` than loopback's while
        the server listens on loopback, or from another site's page; None to let it in."""
        given = request.query.get("token", "").encode()
        why = None
        if not hmac.compare_digest(given, self._token):
            why = "wrong or missing token"
        elif self.loopback and not is_loopback(request.url.host or ""):
            why = "this server answers to loopback host names only"
        else:
            origin = request.headers.get("Origin")
            if origin is not None:
                o = URL(origin)
                if not o.is_absolute() or (o.host, o.port) != (request.url.host, request.url.port):
                    why = "cross-origin request"
        if why is None:
            return None
        response = web.Response(status=403, text=f"mspp serve: {why}\n")
        response.force_close()
        return response

    # -- routes ----------------------------------------------------------------------------

    async def page(self, request: web.Request) -> web.StreamResponse:
        """The page, for a request with the token."""
        return self.refusal(request) or web.Response(
            body=self.page_html, content_type="text/html", charset="utf-8"
        )

    async def asset(self, request: web.Request) -> web.Response:
        """The page's script and style."""
        name = request.path.lstrip("/")
        return web.Response(body=self.static[name], content_type=STATIC[name], charset="utf-8")

    async def websocket(self, request: web.Request) -> web.StreamResponse:
        """One page's socket: its session's messages in, its frames out."""
        refused = self.refusal(request)
        if refused is not None:
            return refused
        if len(self.clients) >= self.max_clients:
            response = web.Response(status=503, text="mspp serve: too many clients\n")
            response.force_close()
            return response
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE_BYTES, heartbeat=30, compress=False)
        await ws.prepare(request)
        client = Client(ws, Session(self.state, self.size))
        client.wake.set()  # the first frame
        self.clients.add(client)
        frames = None
        try:
            await client.send(client.session.describe())  # before any frame
            frames = asyncio.create_task(self._frames(client))
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    break
                await self._message(client, msg.data)
                if frames.done():  # the frame loop gave up on this client
                    break
        except (ConnectionError, TimeoutError):
            pass
        finally:
            self.clients.discard(client)
            await ws.close()
            if frames is not None:
                frames.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await frames  # a bug in the frame loop is raised (and logged by aiohttp)
        return ws

    async def _message(self, client: Client, text: str) -> None:
        try:
            msg = json.loads(text, parse_constant=_refuse_constant)
        except ValueError as exc:
            await client.send(dict(type="error", message=f"not a JSON message: {exc}"))
            return
        if isinstance(msg, dict) and msg.get("type") == "ack":
            frame = msg.get("id")
            if isinstance(frame, int) and client.acked < frame <= client.sent:
                client.acked = frame
                client.wake.set()
            return
        reply = client.session.handle(msg, time.monotonic())
        client.wake.set()
        if reply is not None:
            await client.send(reply)

    async def _frames(self, client: Client) -> None:
        """Send the client the frames it is owed, while it has room for them."""
        session = client.session
        try:
            while True:
                if not client.wake.is_set():
                    settle = session.settles_in(time.monotonic())
                    try:
                        await asyncio.wait_for(client.wake.wait(), settle)
                    except TimeoutError:  # a wheel interaction ended: the still frame
                        pass
                client.wake.clear()
                if client.sent - client.acked >= MAX_IN_FLIGHT:
                    continue
                job = session.next_job(time.monotonic())
                if job is None:
                    continue
                try:
                    frame = await self.worker.render(job)
                except MsppError as exc:
                    await client.send(dict(type="error", message=str(exc)))
                    continue
                client.sent += 1
                camera = job.kwargs["camera"]
                header = dict(
                    id=client.sent,
                    mime=frame.mime,
                    width=job.size[0],
                    height=job.size[1],
                    preview=job.preview,
                    seq=job.seq,
                    version=job.version,
                    wait_ms=round(frame.wait_ms, 2),
                    render_ms=round(frame.render_ms, 2),
                    encode_ms=round(frame.encode_ms, 2),
                    azimuth=camera.azimuth,
                    elevation=camera.elevation,
                )
                await client.send(frame_message(header, frame.data))
                client.wake.set()  # the state may have moved on while this frame rendered
        except (ConnectionError, TimeoutError):
            await client.ws.close()  # gone, or reads nothing: the receive loop ends too


@web.middleware
async def _headers(request: web.Request, handler: Callable) -> web.StreamResponse:
    response = await handler(request)
    if not isinstance(response, web.WebSocketResponse):
        response.headers.update(HEADERS)
    return response


def url_for(host: str, port: int, token: str) -> str:
    """The URL to open: the host as given (an unspecified address as this machine's name),
    with the token."""
    try:
        unspecified = ipaddress.ip_address(host).is_unspecified
    except ValueError:
        unspecified = False
    shown = socket.gethostname() if unspecified else host
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{port}/?token={token}"


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host``:``port`` (port 0: a free one).

    Raises
    ------
    MsppError
        The host does not resolve or is not this machine's, or the port is taken.
    """
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
        return socket.create_server((host, port), family=family)
    except OSError as exc:
        why = exc.strerror or str(exc)
        raise MsppError(f"cannot listen on {host}:{port}: {why}") from None


def serve(
    state: ViewerState,
    size: tuple[int, int],
    *,
    host: str = "127.0.0.1",
    port: int = 8000,
    token: str | None = None,
    max_clients: int = DEFAULT_MAX_CLIENTS,
    announce: Callable[[str], None] = print,
) -> None:
    """Serve ``state`` to browsers until interrupted (Ctrl+C) or terminated (SIGTERM).

    The port is bound first, then the GL context made and a first frame rendered before any
    page is served, so that a port in use, a host that cannot be bound, a driver problem or a
    bad setting fails at once (:class:`MsppError`).

    Parameters
    ----------
    state : ViewerState
        The scene each new page starts from.
    size : (W, H)
        The frame size.
    host, port : str, int
        Where to listen (port 0: a free port, announced).
    token : str, optional
        The token pages must carry; by default a new random one.
    max_clients : int
        Pages connected at once, at most.
    announce : callable
        Called with the lines to print once the server listens (the URL with its token).
    """
    token = token or new_token()
    sock = bind(host, port)
    try:
        worker = RenderWorker(size, state.settings)
        try:
            state.max_targets = worker.max_targets
            state.check_settings()
            worker.render_now(Session(state, size).next_job(0.0))  # compile, upload, check
            server = Server(
                state, size, worker, token, loopback=is_loopback(host), max_clients=max_clients
            )
            url = url_for(host, sock.getsockname()[1], token)
            asyncio.run(_listen(server, sock, url, announce))
        finally:
            worker.close()
    finally:
        sock.close()


async def _listen(server: Server, sock: socket.socket, url: str, announce) -> None:
    runner = web.AppRunner(server.app(), access_log=None, handle_signals=False)
    await runner.setup()
    try:
        await web.SockSite(runner, sock).start()
        stop = asyncio.Event()
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
        announce(f"mspp serve: {server.state.frames[0].name} at\n    {url}")
        if not server.loopback:
            announce("Listening beyond this machine: anyone with the token can view the volume.")
        announce("(Ctrl+C stops the server)")
        await stop.wait()
    finally:
        await runner.cleanup()
