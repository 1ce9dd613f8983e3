"""Frame-parallel rendering on Dask distributed (mspp.distributed, ALGORITHMS.md §10): a batch
on two real worker processes on 127.0.0.1 equals the serial frames bit for bit, also when a
worker is killed mid-batch and its nanny restarts it; an unreachable scheduler is one error
line; ``MSPP_EGL_DEVICE`` picks (and checks) the EGL device."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

import mspp
from mspp.animate import orbit
from mspp.cli import main
from mspp.gpu.context import DEVICE_ENV, create_context, egl_device

distributed = pytest.importorskip("distributed")

from mspp.distributed import connect, render_frames  # noqa: E402

SIZE = (48, 40)
SETTINGS = mspp.RenderSettings(slices=48, light_size=48)


def _volume() -> mspp.Volume:
    z, y, x = np.mgrid[-1:1:24j, -1:1:28j, -1:1:32j]
    blob = np.exp(-4 * ((x - 0.2) ** 2 + y**2 + (z + 0.1) ** 2))
    shell = np.exp(-40 * (np.sqrt(x**2 + y**2 + z**2) - 0.7) ** 2)
    return mspp.Volume((blob + 0.6 * shell).astype(np.float32), spacing=(1.0, 1.0, 1.5))


def _frames() -> list[dict]:
    """An orbit, then a sweep of transfer functions, lights and methods."""
    frames: list[dict] = [{"camera": c} for c in orbit(mspp.Camera(elevation=20), 6, 15)]
    frames += [{"tf": tf} for tf in ("grayscale", "viridis", "ct-soft")]
    frames += [{"light": mspp.DirectionalLight(direction=d)} for d in ((1, -1, -1), (0, 0, -1))]
    frames += [{"method": m} for m in ("half-angle", "mspp", "view-aligned", "mip")]
    return frames


SHARED = {"tf": "ct-bone", "window": (0.05, 1.2)}


def _serial(make_renderer, frames: list[dict]) -> list[np.ndarray]:
    r = make_renderer(SIZE, settings=SETTINGS)
    volume = _volume()
    return [r.render(volume, **{**SHARED, **f}) for f in frames]


@pytest.fixture(scope="module")
def client():
    """Two worker processes (one thread each) on 127.0.0.1, stopped after the module."""
    with connect("local:2") as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def _renderer_ids(dask_worker) -> list[int]:
    return sorted(map(id, dask_worker.plugins["mspp-renderer"]._renderers.values()))


def _pids(client) -> dict[str, int]:
    return client.run(os.getpid)


def test_batch_equals_the_serial_frames(client, make_renderer):
    frames = _frames()
    seen = []
    images = render_frames(
        client,
        _volume(),
        frames,
        size=SIZE,
        settings=SETTINGS,
        shared=SHARED,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert seen == [(k, len(frames)) for k in range(1, len(frames) + 1)]
    serial = _serial(make_renderer, frames)
    assert len(images) == len(serial)
    for k, (a, b) in enumerate(zip(images, serial, strict=True)):
        assert a.shape == (SIZE[1], SIZE[0], 4) and a.dtype == np.uint8
        assert np.array_equal(a, b), f"frame {k} differs from the serial frame"
    # the orbit's frames differ from one another (the batch is not one image repeated; MSPP
    # and half-angle give one image, by design)
    assert len({img.tobytes() for img in images[:6]}) == 6
    # both worker processes rendered, each with its one renderer
    renderers = client.run(_renderer_ids)
    assert [len(ids) for ids in renderers.values()] == [1, 1]
    # the same volume again at once (a second scatter of it once raced the first's release):
    # the workers keep their renderers from batch to batch
    again = render_frames(
        client, _volume(), frames[:3], size=SIZE, settings=SETTINGS, shared=SHARED
    )
    assert all(np.array_equal(a, b) for a, b in zip(again, serial, strict=False))
    assert client.run(_renderer_ids) == renderers


def test_a_killed_worker_loses_no_frame(client, make_renderer):
    frames = [{"camera": c} for c in orbit(mspp.Camera(elevation=25), 24)]
    before = _pids(client)
    killed = []

    def kill_one(done, total):
        if not killed:
            assert done < total, "the batch finished before a worker could be killed"
            busy = [a for a, keys in client.processing().items() if keys] or list(before)
            killed.append(before[busy[0]])
            os.kill(killed[0], signal.SIGKILL)

    images = render_frames(
        client, _volume(), frames, size=SIZE, settings=SETTINGS, shared=SHARED, progress=kill_one
    )
    assert killed
    serial = _serial(make_renderer, frames)
    for k, (a, b) in enumerate(zip(images, serial, strict=True)):
        assert np.array_equal(a, b), f"frame {k} differs from the serial frame"
    # the nanny started a new worker process in the killed one's place
    client.wait_for_workers(2, timeout=60)
    after = set(_pids(client).values())
    assert killed[0] not in after and len(after) == 2


def test_a_cancelled_frame_is_submitted_again(client, make_renderer, monkeypatch):
    """A frame the scheduler cancels (as it does when a dead worker held data the frame
    needed) is scattered and submitted again; the batch still equals the serial one."""
    frames = [{"camera": c} for c in orbit(mspp.Camera(elevation=10), 8)]
    cancelled, submitted = [], []
    submit = client.submit

    def counted(*args, **kwargs):
        submitted.append(args[1])  # the frame number
        return submit(*args, **kwargs)

    monkeypatch.setattr(client, "submit", counted)

    def cancel_one(done, total):
        if cancelled:
            return
        keys = [k for ks in client.processing().values() for k in ks]
        if keys:
            f = distributed.Future(keys[-1], client)  # the last queued: not yet started
            client.cancel([f])
            cancelled.append(keys[-1])

    images = render_frames(
        client, _volume(), frames, size=SIZE, settings=SETTINGS, shared=SHARED, progress=cancel_one
    )
    assert cancelled  # a frame was cancelled while the batch ran, and submitted again
    assert len(submitted) == len(frames) + 1 and sorted(set(submitted)) == list(range(8))
    for k, (a, b) in enumerate(zip(images, _serial(make_renderer, frames), strict=True)):
        assert np.array_equal(a, b), f"frame {k} differs from the serial frame"


def test_frames_stream_in_order_with_few_in_flight(client, make_renderer):
    """iter_frames gives the frames in order with at most ``ahead`` submitted beyond the next
    one; closing it early cancels what is queued."""
    from mspp.distributed import iter_frames

    frames = [{"camera": c} for c in orbit(mspp.Camera(elevation=-15), 6)]
    in_flight = []
    kw = dict(size=SIZE, settings=SETTINGS, shared=SHARED, ahead=2)
    done = lambda d, t: in_flight.append(sum(len(v) for v in client.processing().values()))  # noqa: E731
    images = list(iter_frames(client, _volume(), frames, progress=done, **kw))
    assert max(in_flight) <= 3
    for k, (a, b) in enumerate(zip(images, _serial(make_renderer, frames), strict=True)):
        assert np.array_equal(a, b), f"frame {k} differs from the serial frame"
    gen = iter_frames(client, _volume(), frames, **kw)
    assert np.array_equal(next(gen), images[0])
    gen.close()  # the rest cancelled
    deadline = time.time() + 10
    while any(client.processing().values()) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(client.processing().values())


def test_the_cli_turntable_on_dask_equals_the_serial_one(client, tmp_path, gl):
    src = tmp_path / "vol.npy"
    np.save(src, _volume().data)
    common = ["--size", "32x24", "--slices", "16", "--light-size", "32", "--turntable", "4"]
    serial, local, remote = (tmp_path / f"{n}.gif" for n in ("serial", "local", "remote"))
    assert main(["render", str(src), "-o", str(serial), *common]) == 0
    assert main(["render", str(src), "-o", str(local), *common, "--dask", "local:2"]) == 0
    address = client.scheduler.address
    assert main(["render", str(src), "-o", str(remote), *common, "--dask", address]) == 0
    assert serial.read_bytes() == local.read_bytes() == remote.read_bytes()


def test_a_time_series_on_dask_equals_the_serial_one(client, tmp_path, gl):
    from PIL import Image

    folder = tmp_path / "steps"
    folder.mkdir()
    base = _volume().data
    for k in range(4):  # a blob that grows: every step differs, the first sets the window
        np.save(folder / f"t{k:02d}.npy", base * (1.0 + 0.3 * k))
    common = ["--size", "32x24", "--slices", "16", "--light-size", "32", "--fps", "4"]
    serial, remote = tmp_path / "serial.gif", tmp_path / "remote.gif"
    assert main(["series", str(folder), "-o", str(serial), *common]) == 0
    address = client.scheduler.address
    assert main(["series", str(folder), "-o", str(remote), *common, "--dask", address]) == 0
    assert serial.read_bytes() == remote.read_bytes()
    with Image.open(serial) as im:
        assert im.n_frames == 4


def test_an_unreachable_scheduler_is_one_error_line(tmp_path, capsys):
    src = tmp_path / "vol.npy"
    np.save(src, _volume().data)
    out = tmp_path / "spin.gif"
    t0 = time.monotonic()
    argv = ["render", str(src), "-o", str(out), "--turntable", "2", "--dask", "tcp://127.0.0.1:1"]
    assert main(argv) == 2
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("mspp: error: cannot reach the Dask scheduler at tcp://127.0.0.1:1")
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--dask", "local:2"], "--dask applies to a turntable"),
        (["--turntable", "2", "--dask", "local:0"], "local:N takes 1..256 workers"),
        (["--turntable", "2", "--dask", "local:two"], "local:N needs a number of workers"),
    ],
)
def test_dask_option_mistakes(tmp_path, capsys, argv, message):
    src = tmp_path / "vol.npy"
    np.save(src, _volume().data)
    suffix = ".gif" if "--turntable" in argv else ".png"
    assert main(["render", str(src), "-o", str(tmp_path / f"x{suffix}"), *argv]) == 2
    assert message in capsys.readouterr().err


def test_egl_device_from_the_environment(monkeypatch):
    monkeypatch.delenv(DEVICE_ENV, raising=False)
    assert egl_device() is None
    monkeypatch.setenv(DEVICE_ENV, "0")
    assert egl_device() == 0
    ctx = create_context()  # llvmpipe: the one EGL device there is
    try:
        assert ctx.error == "GL_NO_ERROR"
    finally:
        ctx.release()
    monkeypatch.setenv(DEVICE_ENV, "7")
    with pytest.raises(mspp.GLError, match=rf"{DEVICE_ENV}=7: no such EGL device"):
        create_context()
    for bad in ("-1", "gpu0", "1.5"):
        monkeypatch.setenv(DEVICE_ENV, bad)
        with pytest.raises(mspp.InputError, match=f"{DEVICE_ENV} must be an EGL device index"):
            create_context()


def test_bench_table_parallel_quick(tmp_path, gl):
    src = tmp_path / "blob.npy"
    np.save(src, _volume().data)
    out = tmp_path / "bench"
    argv = ["bench", "--table", "parallel", "--quick", "--workers", "2", "--no-progress"]
    argv += ["--ranks", "2"]  # and one sort-last frame on 2 MPI ranks (mspp.bench.mpi)
    assert main([*argv, "-o", str(out), "--datasets", str(src)]) == 0
    md = (out / "quick-parallel.md").read_text()
    assert "| serial, in this process | 8 |" in md and "| Dask, 2 workers | 8 |" in md
    assert "bit for bit" in md
    assert "| mspp-fused | one process |" in md and "| mspp-fused | 2 ranks |" in md
    mpi_rows = (out / "quick-parallel-mpi.csv").read_text().splitlines()
    assert mpi_rows[0].startswith("method,ranks,frames,frame_ms") and len(mpi_rows) == 3
    rows = (out / "quick-parallel.csv").read_text().splitlines()
    assert rows[0].startswith("workers,frames,seconds,fps") and len(rows) == 3
    with pytest.raises(SystemExit):
        main(["bench", "--table", "parallel", "--workers", "0"])
    assert main(["bench", "--table", "parallel", "--peers", "vtk"]) == 2
    assert main(["bench", "--workers", "2", "--quick"]) == 2
