"""Zarr (v2, v3) and OME-Zarr input: stores the tests write, read voxel for voxel, spacing and
units from the multiscales; over file:// and a local HTTP server; read chunk-wise within the
memory budget; bad stores (missing chunks, inconsistent multiscales, a refusing URL) give one
``mspp: error:`` line, exit 2 and no output."""

from __future__ import annotations

import functools
import http.server
import socket
import threading
import tracemalloc
import warnings

import numpy as np
import pytest

import mspp
from mspp.cli import main

zarr = pytest.importorskip("zarr")

AXES = [
    {"name": "c", "type": "channel"},
    {"name": "z", "type": "space", "unit": "micrometer"},
    {"name": "y", "type": "space", "unit": "micrometer"},
    {"name": "x", "type": "space", "unit": "micrometer"},
]


@pytest.fixture
def volume(rng):
    return rng.integers(0, 4000, (20, 30, 40)).astype(np.uint16)


def _array(path, a, fmt, chunks=(8, 16, 16)):
    z = zarr.create_array(path, shape=a.shape, chunks=chunks, dtype=a.dtype, zarr_format=fmt)
    z[:] = a
    return z


def _ome(path, a, fmt, scales=((2.0, 0.5, 0.25), (4.0, 1.0, 0.5)), axes=AXES, extra=None):
    """An OME-Zarr image (0.4 on zarr v2, 0.5 on v3) of ``a`` (z, y, x) with a channel axis and
    a level per scale (each level ``a`` decimated by 2 more)."""
    g = zarr.open_group(path, mode="w", zarr_format=fmt)
    datasets = []
    for i, s in enumerate(scales):
        level = a[:: 2**i, :: 2**i, :: 2**i][None]
        g.create_array(str(i), shape=level.shape, chunks=(1, 8, 8, 8), dtype=a.dtype)[:] = level
        datasets.append(
            {"path": str(i), "coordinateTransformations": [{"type": "scale", "scale": [1, *s]}]}
        )
    ms = {"version": "0.4", "axes": axes, "datasets": datasets, **(extra or {})}
    if fmt == 2:
        g.attrs["multiscales"] = [ms]
    else:
        g.attrs["ome"] = {"version": "0.5", "multiscales": [{**ms, "version": "0.5"}]}
    return g


@pytest.mark.parametrize("fmt", [2, 3])
def test_plain_zarr_voxel_for_voxel(tmp_path, volume, fmt):
    _array(tmp_path / "a.zarr", volume, fmt)
    v = mspp.load(tmp_path / "a.zarr")
    assert isinstance(v.data, np.ndarray) and v.data.dtype == volume.dtype
    np.testing.assert_array_equal(v.data, volume)
    assert v.spacing == (1.0, 1.0, 1.0)
    assert v.meta["format"] == "zarr" and v.meta["zarr"].startswith(f"v{fmt}")
    np.testing.assert_array_equal(mspp.load(f"file://{tmp_path / 'a.zarr'}").data, volume)


@pytest.mark.parametrize("fmt", [2, 3])
def test_ome_zarr_levels_spacing_units(tmp_path, volume, fmt):
    _ome(tmp_path / "o.zarr", volume, fmt)
    v = mspp.load(tmp_path / "o.zarr")
    np.testing.assert_array_equal(v.data, volume)
    assert v.spacing == (0.25, 0.5, 2.0)  # (sx, sy, sz) from the (c, z, y, x) scale
    assert v.meta["format"] == "ome-zarr" and v.meta["units"] == "micrometer"
    v1 = mspp.load(tmp_path / "o.zarr", level=1)
    np.testing.assert_array_equal(v1.data, volume[::2, ::2, ::2])
    assert v1.spacing == (0.5, 1.0, 4.0)


def test_ome_zarr_global_scale_multiplies(tmp_path, volume):
    extra = {"coordinateTransformations": [{"type": "scale", "scale": [1, 10, 10, 10]}]}
    _ome(tmp_path / "o.zarr", volume, 2, extra=extra)
    assert mspp.load(tmp_path / "o.zarr").spacing == (2.5, 5.0, 20.0)


def test_over_budget_read_chunkwise_and_downsampled(tmp_path, rng):
    a = rng.integers(0, 255, (128, 128, 128)).astype(np.uint8)
    _array(tmp_path / "big.zarr", a, 3, chunks=(2, 128, 128))
    budget = a.nbytes // 4
    tracemalloc.start()
    with pytest.warns(mspp.MsppWarning, match="downsampled by 2"):
        v = mspp.load(tmp_path / "big.zarr", max_bytes=budget)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert v.data.shape == (64, 64, 64)
    assert peak < a.nbytes / 2, peak  # slab by slab: never the whole volume, nor its floats
    want = a.reshape(64, 2, 64, 2, 64, 2).mean(axis=(1, 3, 5))
    assert np.abs(v.data.astype(float) - want).max() <= 0.5
    assert v.spacing == (2.0, 2.0, 2.0)


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


class _NoListing(_Quiet):
    """Like most web servers and object stores seen over HTTP: no folder listings."""

    def list_directory(self, path):
        self.send_error(404)


@pytest.fixture(params=[_Quiet, _NoListing], ids=["listing", "no listing"])
def http_root(tmp_path, request):
    """A local HTTP server on 127.0.0.1 serving ``tmp_path`` (its URL, and whether it lists
    folders); stopped after the test."""
    handler = functools.partial(request.param, directory=str(tmp_path))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", request.param is _Quiet
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


@pytest.mark.parametrize("fmt", [2, 3])
def test_http_store(tmp_path, http_root, volume, fmt):
    pytest.importorskip("fsspec")
    pytest.importorskip("aiohttp")
    _ome(tmp_path / "o.zarr", volume, fmt)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        v = mspp.load(f"{http_root[0]}/o.zarr")
    np.testing.assert_array_equal(v.data, volume)
    assert v.spacing == (0.25, 0.5, 2.0)
    told = [str(w.message) for w in said]
    assert told == ([] if http_root[1] else [told[0]]), told
    assert http_root[1] or "the server lists no chunks" in told[0]


def test_http_missing_chunk_refused_where_the_server_lists(tmp_path, volume):
    _array(tmp_path / "m.zarr", volume, 3)
    (tmp_path / "m.zarr" / "c" / "1" / "0" / "0").unlink()
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_Quiet, directory=str(tmp_path))
    )
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/m.zarr"
        with pytest.raises(mspp.InputError, match="1 of 18 chunks are missing"):
            mspp.load(url)
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def test_progress_bar_on_stderr_for_slow_reads(tmp_path, volume, monkeypatch, capsys):
    from mspp import progress
    from mspp.io import zarrstore

    _array(tmp_path / "a.zarr", volume, 2, chunks=(2, 30, 40))
    monkeypatch.setattr(zarrstore, "SLAB_BYTES", 1)  # one chunk of z at a time: 10 slabs
    clock = iter(range(0, 1000, 2))  # every look at the clock 2 s later
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    monkeypatch.setenv("FORCE_COLOR", "1")  # rich draws as on a terminal
    mspp.load(tmp_path / "a.zarr")
    err = capsys.readouterr()
    assert "reading a.zarr" in err.err and "reading" not in err.out
    monkeypatch.delenv("FORCE_COLOR")
    mspp.load(tmp_path / "a.zarr")  # captured stderr is no terminal: no bar
    assert capsys.readouterr().err == ""


def test_cli_info_and_render_zarr(tmp_path, volume, capsys, gl):
    _ome(tmp_path / "o.zarr", volume, 3)
    assert main(["info", str(tmp_path / "o.zarr"), "--level", "1"]) == 0
    out = capsys.readouterr().out
    assert "ome-zarr" in out and "micrometer" in out
    png = tmp_path / "o.png"
    argv = ["render", str(tmp_path / "o.zarr"), "-o", str(png), "--size", "64x64", "--slices", "32"]
    assert main(argv) == 0, capsys.readouterr().err
    assert png.stat().st_size > 0
    assert len(mspp.load_series(tmp_path / "o.zarr")) == 1  # mspp view: one volume


def test_dask_and_xarray_arrays(volume):
    da = pytest.importorskip("dask.array")
    xr = pytest.importorskip("xarray")
    lazy = da.from_array(volume, chunks=(8, 8, 8))
    np.testing.assert_array_equal(mspp.as_volume(lazy).data, volume)
    arr = xr.DataArray(
        lazy.transpose(2, 1, 0), dims=("x", "y", "z"), coords={"z": np.arange(20) * 3.0}
    )
    v = mspp.as_volume(arr)
    np.testing.assert_array_equal(v.data, volume)
    assert v.spacing == (1.0, 1.0, 3.0)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bad(tmp_path, volume, case):
    if case == "missing chunk":
        _array(tmp_path / "m.zarr", volume, 2)
        (tmp_path / "m.zarr" / "1.0.0").unlink()
        return tmp_path / "m.zarr", [], "1 of 18 chunks are missing"
    if case == "missing chunk v3":
        _array(tmp_path / "m.zarr", volume, 3)
        (tmp_path / "m.zarr" / "c" / "1" / "0" / "0").unlink()
        return tmp_path / "m.zarr", [], "1 of 18 chunks are missing"
    if case == "axes count":
        _ome(tmp_path / "o.zarr", volume, 2, axes=AXES[1:])
        return tmp_path / "o.zarr", [], "axes (3) do not match the array's 4-D"
    if case == "scale length":
        _ome(tmp_path / "o.zarr", volume, 3, scales=((1, 1, 1), (1, 1)))
        return tmp_path / "o.zarr", [], "level 1: a scale transform has 3 values for the 4 axes"
    if case == "level out of range":
        _ome(tmp_path / "o.zarr", volume, 2)
        return tmp_path / "o.zarr", ["--level", "5"], "level 5 not in the multiscales' 0..1"
    if case == "channels":
        g = zarr.open_group(tmp_path / "c.zarr", mode="w", zarr_format=2)
        g.create_array("0", shape=(2, 4, 4, 4), dtype="u1")[:] = 1
        g.attrs["multiscales"] = [{"axes": AXES, "datasets": [{"path": "0"}]}]
        return tmp_path / "c.zarr", [], "axis 'c' has 2 entries"
    if case == "group without multiscales":
        g = zarr.open_group(tmp_path / "g.zarr", mode="w", zarr_format=3)
        g.create_array("raw", shape=(4, 4, 4), dtype="u1")[:] = 1
        return tmp_path / "g.zarr", [], "no OME multiscales metadata; give the path of one"
    if case == "refusing URL":
        return f"http://127.0.0.1:{_closed_port()}/o.zarr", [], "cannot read zarr store http://"
    raise AssertionError(case)


BAD = [
    "missing chunk",
    "missing chunk v3",
    "axes count",
    "scale length",
    "level out of range",
    "channels",
    "group without multiscales",
    "refusing URL",
]


@pytest.mark.parametrize("case", BAD)
def test_bad_store_one_error_line_exit_2_no_output(tmp_path, volume, capsys, case):
    if case == "refusing URL":
        pytest.importorskip("aiohttp")
    path, extra, message = _bad(tmp_path, volume, case)
    out = tmp_path / "out.png"
    code = main(["render", str(path), *extra, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mspp: error:"), err
    assert message in lines[0] and "Traceback" not in err
    assert not out.exists()


def test_missing_chunks_fill_reads_fill_value(tmp_path, volume):
    _array(tmp_path / "m.zarr", volume, 2)
    (tmp_path / "m.zarr" / "0.0.0").unlink()
    v = mspp.load(tmp_path / "m.zarr", missing_chunks="fill")
    assert not v.data[:8, :16, :16].any()
    np.testing.assert_array_equal(v.data[8:], volume[8:])
