"""Frame-parallel rendering on Dask distributed (ALGORITHMS.md §10).

A batch of independent frames (an orbit, a time series, a sweep of transfer functions, lights
or methods) becomes one Dask task per frame. Each worker process holds one EGL context and one
:class:`~mspp.renderer.Renderer` (:class:`RendererPlugin`, created on the worker's first frame,
in the thread that renders) and reuses it for every frame it is given; the volume and the
keywords the frames share are scattered to every worker once; the images come back in the
order of the frames. Scheduling, transport, retries and worker restarts are Dask's.

Each worker renders with the settings and the size of the serial run and through the same
:meth:`Renderer.render`, so a batch gives the serial images bit for bit (on one driver).

On a machine with several GPUs, start one worker per GPU, each with its own
``MSPP_EGL_DEVICE`` (:mod:`mspp.gpu.context`); see docs/parallel.md.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import CancelledError
from contextlib import contextmanager

import numpy as np

from .errors import MsppError
from .renderer import Renderer, check_size
from .scene import RenderSettings, Volume

try:
    from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker
except ImportError:  # the parallel extra is not installed: connect() says how to install it
    Client = LocalCluster = as_completed = get_worker = None
    WorkerPlugin = object

__all__ = [
    "CONNECT_TIMEOUT",
    "PLUGIN_NAME",
    "RendererPlugin",
    "connect",
    "iter_frames",
    "render_frames",
]

PLUGIN_NAME = "mspp-renderer"
CONNECT_TIMEOUT = 5.0
"""Seconds :func:`connect` waits for a scheduler before giving up."""
RESUBMITS = 3
"""How often a frame the scheduler cancelled (its worker died holding data it needed) is
submitted again, with the volume scattered again, before the batch fails."""
MAX_LOCAL_WORKERS = 256
_LOCAL = re.compile(r"^local:(\d+)$")


class RendererPlugin(WorkerPlugin):
    """The worker's renderer: one per worker process (per rendering thread, should a worker
    have several), created on its first frame and kept until the worker closes."""

    name = PLUGIN_NAME

    def __init__(self) -> None:
        self._renderers: dict[int, Renderer] = {}

    def setup(self, worker) -> None:
        self._renderers = {}

    def teardown(self, worker) -> None:
        # GL objects belong to the rendering thread's context, which is not current here;
        # the worker process is ending, and its contexts with it.
        self._renderers.clear()

    def renderer(self, size: tuple[int, int], settings: RenderSettings) -> Renderer:
        """This thread's renderer at ``size`` with ``settings`` as its defaults."""
        r = self._renderers.get(threading.get_ident())
        if r is None:
            r = self._renderers[threading.get_ident()] = Renderer(size=size, settings=settings)
        r.size = size
        r.settings = settings
        return r


def _has_plugin(dask_worker) -> bool:
    return PLUGIN_NAME in dask_worker.plugins


def _render_frame(
    index: int,
    volume: Volume | None,
    shared: dict,
    frame: dict,
    size: tuple[int, int],
    settings: RenderSettings,
) -> tuple[int, np.ndarray]:
    """One frame on the worker that runs it (a Dask task)."""
    plugin = get_worker().plugins[PLUGIN_NAME]
    r = plugin.renderer(size, settings)
    kw = {**shared, **frame}
    source = kw.pop("volume", None)
    return index, r.render(volume if source is None else source.load(), **kw)


def render_frames(
    client: Client, volume: Volume | None, frames: Sequence[dict], **kwargs
) -> list[np.ndarray]:
    """Render ``frames`` on the workers of ``client``, in parallel; the images in order.

    Parameters
    ----------
    client : distributed.Client
        From :func:`connect`, or any client whose workers have mspp installed (one thread per
        worker is best: each rendering thread holds its own GL context).
    volume : Volume or None
        Scattered to every worker once (None: every frame brings its own).
    frames : sequence of dict
        Per frame, the keywords of :meth:`Renderer.render` that differ between frames
        (``camera``, ``light``, ``tf``, ``method``...): small and picklable. A ``volume``
        entry is an object whose ``load()`` gives that frame's volume, called on the worker
        (a time step read from the files by the worker itself,
        :class:`mspp.series.StepRef`) instead of ``volume``.
    size, settings
        The image size and the renderer's default settings, as ``Renderer(size, settings=)``
        would have in a serial run.
    shared : dict, optional
        Keywords every frame takes (the transfer function, meshes...), scattered once; a
        frame's own keywords override them.
    progress : callable, optional
        ``progress(done, total)`` after each frame comes back (in the order they finish).
    ahead : int, optional
        Frames submitted beyond the next one to give back (:func:`iter_frames`).

    Returns
    -------
    list of numpy.ndarray
        ``(H, W, 4)`` uint8 per frame, in the order of ``frames``: bit for bit what
        ``Renderer(size, settings=settings).render(volume, **shared, **frame)`` gives.
    """
    return list(iter_frames(client, volume, frames, **kwargs))


def iter_frames(
    client: Client,
    volume: Volume | None,
    frames: Sequence[dict],
    *,
    size: Sequence[int] = (512, 512),
    settings: RenderSettings | None = None,
    shared: dict | None = None,
    progress: Callable[[int, int], None] | None = None,
    ahead: int | None = None,
) -> Iterator[np.ndarray]:
    """:func:`render_frames` as a generator: the images in the frames' order as soon as each
    and those before it are back, with at most ``ahead`` frames submitted beyond the next one
    to give (default: four per worker, at least 8), so that a long batch (a time series
    written to an MP4) holds a bounded number of images, not all of them. Closing the
    generator cancels what is still queued."""
    size = check_size(size)
    settings = settings or RenderSettings()
    # once per cluster: registering again would replace every worker's plugin, and with it
    # the renderer (context, shaders, textures) the last batch left there
    held = client.run(_has_plugin).values()
    if not held or not all(held):
        client.register_plugin(RendererPlugin(), name=PLUGIN_NAME)
    frames = list(frames)
    if ahead is None:
        ahead = max(8, 4 * len(client.scheduler_info().get("workers", ())))

    def scatter():
        # hash=False: keys of their own, so a batch right after one with the same volume
        # does not race the release of the last batch's (same-named) copies
        return client.scatter([volume, dict(shared or {})], broadcast=True, hash=False)

    refs = scatter()
    pending: dict = {}  # future -> frame number
    queue = as_completed([], with_results=True)

    def submit(k: int) -> None:
        f = client.submit(_render_frame, k, *refs, dict(frames[k]), size, settings, pure=False)
        pending[f] = k
        queue.add(f)

    tries = [0] * len(frames)
    ready: dict[int, np.ndarray] = {}
    given = submitted = done = 0
    try:
        while given < len(frames):
            while submitted < len(frames) and submitted < given + ahead:
                submit(submitted)
                submitted += 1
            future, result = next(queue)
            k = pending.pop(future)
            if isinstance(result, CancelledError):
                # the scheduler dropped the frame with a dead worker's data (its copy of
                # the scattered volume): scatter again and resubmit, a few times at most
                tries[k] += 1
                if tries[k] > RESUBMITS:
                    raise MsppError(f"frame {k} was lost on the Dask cluster {tries[k]} times")
                refs = scatter()
                submit(k)
                continue
            ready[k] = result[1]
            done += 1
            if progress is not None:
                progress(done, len(frames))
            while given in ready:
                yield ready.pop(given)
                given += 1
    finally:
        client.cancel(list(pending))  # an interrupted batch leaves nothing queued


@contextmanager
def connect(address: str, timeout: float = CONNECT_TIMEOUT) -> Iterator[Client]:
    """A Dask client for ``address``, closed at the end of the ``with`` block.

    Parameters
    ----------
    address : str
        ``local:N``: a cluster of ``N`` worker processes on this machine (127.0.0.1, one
        thread each, restarted by their nannies should one die), started here and stopped at
        the end; anything else: a running scheduler's address (``tcp://host:8786``).
    timeout : float
        Seconds to wait for the scheduler.

    Raises
    ------
    MsppError
        dask.distributed is not installed, ``local:N`` has a bad ``N``, or the scheduler
        cannot be reached (one line, after at most ``timeout`` seconds).
    """
    if Client is None:
        raise MsppError('--dask needs dask.distributed: pip install "mspp[parallel]"')
    match = _LOCAL.match(address)
    if match:
        n = int(match.group(1))
        if not 1 <= n <= MAX_LOCAL_WORKERS:
            raise MsppError(f"local:N takes 1..{MAX_LOCAL_WORKERS} workers, got {n}")
        with (
            LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
        return
    if address.startswith("local"):
        raise MsppError(f"--dask local:N needs a number of workers, got {address!r}")
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MsppError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
    with client:
        yield client
