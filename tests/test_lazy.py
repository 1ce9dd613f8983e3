"""Lazy volumes (mspp.lazy): zarr, dask and xarray arrays read brick by brick where a frame
needs them. Stores the tests write, read through a store that counts the chunks it hands out:
the statistics pass reads each chunk once, a frame only the chunks under the bricks it needs
(those the transfer function leaves empty are never read), and the image equals the eager one
within 1/255 for every shadowed method and under a memory budget the bricks stream through."""

from __future__ import annotations

import numpy as np
import pytest

import mspp
from mspp.bricks import GHOST
from mspp.cli import main
from mspp.emptyspace import block_min_max
from mspp.lazy import LazyArray, lazy_volume

zarr = pytest.importorskip("zarr")

METHODS = ("half-angle", "mspp", "mspp-fused")
TF = mspp.TransferFunction(((0, 1, 1, 1), (1, 1, 0.5, 0.2)), ((0, 0), (0.3, 0), (1, 0.6)))


class CountingStore(zarr.storage.WrapperStore):
    """A store that records the chunk keys read from it."""

    def __init__(self, store) -> None:
        super().__init__(store)
        self.chunks: list[str] = []

    async def get(self, key, prototype, byte_range=None):
        if "zarr.json" not in key and not key.startswith("."):
            self.chunks.append(key)
        return await super().get(key, prototype, byte_range)


def _blob(shape, centre, radius=0.25, dtype=np.uint8):
    """A bright ball at ``centre`` (fractions z, y, x) in a dark volume, with some noise."""
    z, y, x = (np.linspace(0, 1, n)[:, None, None] for n in shape)
    y, x = y.reshape(1, -1, 1), x.reshape(1, 1, -1)
    r2 = (z - centre[0]) ** 2 + (y - centre[1]) ** 2 + (x - centre[2]) ** 2
    a = np.clip(1 - r2 / radius**2, 0, 1) * 250
    return a.astype(dtype)


def _store(path, a, chunks):
    z = zarr.create_array(
        path, shape=a.shape, chunks=chunks, dtype=a.dtype, config={"write_empty_chunks": True}
    )
    z[:] = a
    store = CountingStore(zarr.storage.LocalStore(path, read_only=True))
    return zarr.open_array(store=store, mode="r"), store


def _chunks_under(layout, bricks, chunks) -> set[tuple[int, int, int]]:
    """The chunks (z, y, x indices) a brick's voxels and its ghost layers lie in."""
    out = set()
    dims = np.asarray(layout.dims)[::-1]
    for b in np.asarray(bricks).tolist():
        origin = np.asarray(layout.origin(b))[::-1]
        lo = np.maximum(origin - GHOST, 0)
        hi = np.minimum(origin + np.asarray(layout.brick)[::-1] + GHOST, dims)
        rng = [range(lo[k] // chunks[k], (hi[k] - 1) // chunks[k] + 1) for k in range(3)]
        out |= {(i, j, k) for i in rng[0] for j in rng[1] for k in rng[2]}
    return out


def _key(idx) -> str:
    return "c/" + "/".join(map(str, idx))


def test_lazy_array_reads_and_statistics_equal_numpy(tmp_path, rng):
    a = rng.integers(0, 3000, (21, 30, 37)).astype(np.uint16)
    z, store = _store(tmp_path / "a.zarr", a, (8, 16, 10))
    lz = LazyArray(z)
    assert lz.shape == a.shape and lz.chunk_grid == (3, 2, 4)
    mn, mx = lz.block_min_max()  # the one pass: every chunk read once
    every = [_key((i, j, k)) for i in range(3) for j in range(2) for k in range(4)]
    assert sorted(store.chunks) == sorted(every) and lz.chunk_reads == len(every)
    emn, emx = block_min_max(a)
    np.testing.assert_array_equal(mn, emn)
    np.testing.assert_array_equal(mx, emx)
    store.chunks.clear()
    lz.stats()  # computed once
    assert store.chunks == []
    np.testing.assert_array_equal(lz.read((3, 5, 7), (20, 29, 33)), a[3:20, 5:29, 7:33])
    np.testing.assert_array_equal(lz[2, 3:9, ::4], a[2, 3:9, ::4])
    v, e = lazy_volume(z), mspp.Volume(a)
    assert v.value_range == e.value_range and v.suggested_window() == e.suggested_window()

    f = rng.normal(size=(17, 12, 19)).astype(np.float32)
    f[3, 4, 5], f[10, 1, 1], f[16, 11, 18] = np.nan, np.inf, -np.inf
    zf, _ = _store(tmp_path / "f.zarr", f, (5, 7, 6))
    lf = LazyArray(zf, flip=(True, False, True))
    flipped = f[::-1, :, ::-1]
    np.testing.assert_array_equal(np.asarray(lf), flipped)
    np.testing.assert_array_equal(lf.read((2, 3, 4), (9, 12, 15)), flipped[2:9, 3:12, 4:15])
    for got, want in zip(lf.block_min_max(), block_min_max(flipped), strict=True):
        np.testing.assert_array_equal(got, want)
    st = lf.stats()
    assert (st.nan, st.inf) == (1, 2)
    assert mspp.lazy_volume(lf).value_range == mspp.Volume(flipped).value_range


@pytest.mark.parametrize("method", METHODS)
def test_frame_reads_only_the_chunks_of_needed_bricks_image_equal(tmp_path, make_renderer, method):
    a = _blob((64, 64, 64), (0.2, 0.25, 0.2), radius=0.15)
    z, store = _store(tmp_path / "b.zarr", a, (16, 16, 16))
    lv = lazy_volume(z)
    kw = dict(tf=TF, window=(0, 255), method=method, slices=96)
    r = make_renderer()
    want = r.render(mspp.Volume(a), **kw)  # eager, one texture
    lv.value_range  # noqa: B018 - the statistics pass reads every chunk once
    store.chunks.clear()
    plan = r.plan(lv, brick_size=16, **kw)
    assert store.chunks == []  # planning reads nothing more
    got = r.execute(plan)
    bp = plan.bricks
    assert 0 < len(bp.needed) < bp.layout.count  # some bricks are empty for this TF
    under = _chunks_under(bp.layout, bp.needed, (16, 16, 16))
    assert sorted(store.chunks) == sorted(map(_key, under))  # each once, no other
    assert len(under) < 64
    assert np.abs(got.astype(int) - want).max() <= 1
    store.chunks.clear()
    r.render(lv, brick_size=16, **kw)  # the next frame: bricks resident, nothing read
    assert store.chunks == []


def test_lazy_bricks_stream_through_a_budget(tmp_path, make_renderer):
    a = _blob((96, 128, 128), (0.5, 0.5, 0.5), radius=0.45)  # 1.5 MiB of uint8
    z, _ = _store(tmp_path / "s.zarr", a, (32, 32, 32))
    lv = lazy_volume(z)
    kw = dict(tf=TF, window=(0, 255), method="half-angle", slices=32)
    r = make_renderer()
    want = r.render(mspp.Volume(a), **kw)
    got = r.render(lv, max_volume_mib=1, brick_size=16, **kw)
    assert r.executor.pool.resident_bytes(("volume", "bricks")) <= 2**20
    assert r.stats.volume_bytes <= 2**20
    assert r._last.bricks.schedule is not None  # streamed within the frame
    assert np.abs(got.astype(int) - want).max() <= 1


def test_dask_and_xarray_lazy(tmp_path, make_renderer):
    da = pytest.importorskip("dask.array")
    xr = pytest.importorskip("xarray")
    a = _blob((24, 32, 40), (0.4, 0.6, 0.5))
    z, store = _store(tmp_path / "d.zarr", a, (8, 8, 8))
    d = da.from_zarr(z)
    lv = lazy_volume(d)
    assert lv.data.chunk_grid == (3, 4, 5)
    # x, y, z dims in another order, z's coordinate decreasing: flipped, its step the spacing
    arr = xr.DataArray(
        d.transpose(2, 1, 0)[:, :, ::-1],
        dims=("x", "y", "z"),
        coords={"z": np.arange(24)[::-1] * 2.5, "x": np.arange(40) * 0.5},
    )
    xv = lazy_volume(arr)
    assert xv.spacing == (0.5, 1.0, 2.5)
    np.testing.assert_array_equal(np.asarray(xv.data), a)
    kw = dict(tf=TF, window=(0, 255), method="mspp", slices=32, brick_size=8)
    r = make_renderer()
    store.chunks.clear()
    for v, eager in ((lv, mspp.Volume(a)), (xv, mspp.as_volume(arr))):
        want = r.render(eager, **kw)  # a DataArray read whole: the same spacing
        got = r.render(v, **kw)
        assert np.abs(got.astype(int) - want).max() <= 1
    assert 0 < len(store.chunks)


def test_load_lazy_ome_zarr_and_the_cli(tmp_path, capsys, gl):
    from .test_zarr import _ome

    a = _blob((20, 32, 40), (0.5, 0.4, 0.6), dtype=np.uint16)
    _ome(tmp_path / "o.zarr", a, 3)
    v = mspp.load(tmp_path / "o.zarr", lazy=True, missing_chunks="fill")
    e = mspp.load(tmp_path / "o.zarr", missing_chunks="fill")
    assert isinstance(v.data, LazyArray) and v.spacing == e.spacing == (0.25, 0.5, 2.0)
    assert v.meta["units"] == "micrometer" and v.data.chunk_reads == 0  # nothing read yet
    v1 = mspp.load(tmp_path / "o.zarr", lazy=True, level=1, missing_chunks="fill")
    assert v1.dims == (20, 16, 10) and v1.spacing == (0.5, 1.0, 4.0)
    np.testing.assert_array_equal(np.asarray(v1.data), a[::2, ::2, ::2])
    np.save(tmp_path / "x.npy", a)  # memory-mapped: read in place, in blocks
    v2 = mspp.load(tmp_path / "x.npy", lazy=True)
    assert isinstance(v2.data, LazyArray) and v2.dims == a.shape[::-1]
    np.testing.assert_array_equal(np.asarray(v2.data[:, 3:9, :]), a[:, 3:9, :])
    np.savez_compressed(tmp_path / "x.npz", a)
    with pytest.raises(mspp.InputError, match="lazy reading is for zarr stores and files"):
        mspp.load(tmp_path / "x.npz", lazy=True)

    store = str(tmp_path / "o.zarr")
    common = ["--missing-chunks", "fill", "--size", "48x48", "--slices", "24", "--tf", "ct-bone"]
    pngs = [tmp_path / "eager.png", tmp_path / "lazy.png"]
    assert main(["render", store, "-o", str(pngs[0]), *common]) == 0
    argv = ["render", store, "-o", str(pngs[1]), "--lazy", "--max-memory", "1", *common]
    assert main([*argv, "--brick-size", "8"]) == 0
    import imageio.v3 as iio

    e, g = (iio.imread(p).astype(int) for p in pngs)
    assert np.abs(e - g).max() <= 1
    capsys.readouterr()
    assert main(["info", store, "--lazy", "--missing-chunks", "fill", "--brick-size", "8"]) == 0
    out = capsys.readouterr().out
    assert "lazily" in out
    assert "60 bricks (5 x 4 x 3) of 8 x 8 x 8 voxels" in out and "holds all" in out
    assert "each read from its chunks when drawn" in out


def test_bad_store_with_lazy_one_error_line(tmp_path, capsys):
    from .test_zarr import _array

    a = np.ones((20, 30, 40), np.uint16)
    _array(tmp_path / "m.zarr", a, 3)
    (tmp_path / "m.zarr" / "c" / "1" / "0" / "0").unlink()
    out = tmp_path / "o.png"
    assert main(["render", str(tmp_path / "m.zarr"), "--lazy", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mspp: error:") and "chunks are missing" in err[0]
    assert not out.exists()


def test_cli_lazy_streams_within_max_memory(tmp_path, capsys, gl):
    """``--lazy --max-memory 1``: a 1.5 MiB store's bricks stream through a pool within 1 MiB
    (the resident atlas and table, ``--stats``' volume memory), the image equal to the
    unlimited render's; without ``--lazy`` the same budget downsamples, announced."""
    import imageio.v3 as iio

    a = _blob((96, 128, 128), (0.5, 0.5, 0.5), radius=0.45)
    _store(tmp_path / "s.zarr", a, (32, 32, 32))
    common = ["--size", "64x64", "--slices", "32", "--method", "half-angle", "--tf", "ct-bone"]
    common += ["--window", "0,255", "--stats"]
    store = str(tmp_path / "s.zarr")
    full, small = tmp_path / "full.png", tmp_path / "small.png"
    assert main(["render", store, "--lazy", "-o", str(full), *common]) == 0
    capsys.readouterr()
    argv = ["render", store, "--lazy", "--max-memory", "1", "--brick-size", "16"]
    assert main([*argv, "-o", str(small), *common]) == 0
    cap = capsys.readouterr()
    assert "downsampled" not in cap.err
    row = next(line for line in cap.out.splitlines() if "volume memory" in line)
    assert float(row.split("│")[2].split()[0]) <= 1.0
    assert np.abs(iio.imread(full).astype(int) - iio.imread(small)).max() <= 1
    assert main(["render", store, "--max-memory", "1", "-o", str(small), *common]) == 0
    assert "downsampled by 2" in capsys.readouterr().err


def test_every_bad_store_refused_with_lazy_too(tmp_path, capsys):
    """The bad stores of test_zarr (missing chunks, inconsistent multiscales, a refusing URL)
    with ``--lazy``: one ``mspp: error:`` line, exit 2, nothing written."""
    from .test_zarr import BAD, _bad

    a = np.ones((20, 30, 40), np.uint16)
    for case in BAD:
        sub = tmp_path / case.replace(" ", "-")
        sub.mkdir()
        path, extra, message = _bad(sub, a, case)
        out = sub / "o.png"
        assert main(["render", str(path), "--lazy", *extra, "-o", str(out)]) == 2, case
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("mspp: error:") and message in err[0], err
        assert not out.exists()


def test_statistics_pass_memory_is_one_slab(tmp_path, monkeypatch):
    """The one pass holds a slab (and its few-MiB pieces) at a time, not the volume: a 24 MiB
    store read in slabs of 1 MiB allocates under 8 MiB at its peak (tracemalloc), the block
    min / max still those of the whole array."""
    import tracemalloc

    from mspp import lazy

    a = np.zeros((96, 512, 512), np.uint8)
    a[20:70, 50:200, 30:420] = 180
    z, _ = _store(tmp_path / "m.zarr", a, (4, 128, 128))
    monkeypatch.setattr(lazy, "SLAB_BYTES", 2**20)
    monkeypatch.setattr(lazy, "PIECE_BYTES", 2**18)
    monkeypatch.setattr(lazy, "SAMPLE_VOXELS", 1e5)  # the auto window's sample: 400 kB
    lz = LazyArray(z, cache_bytes=2**20)
    tracemalloc.start()
    try:
        lz.stats()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20, peak / 2**20
    for got, want in zip(lz.block_min_max(), block_min_max(a), strict=True):
        np.testing.assert_array_equal(got, want)


def test_files_read_in_place_render_as_their_eager_read(tmp_path, make_renderer):
    """--lazy for an uncompressed NRRD (memory-mapped): bricks read from the file where they
    lie, the image equal to the eager read's; a gzip NRRD is refused in one line."""
    nrrd = pytest.importorskip("nrrd")
    a = _blob((24, 28, 32), (0.5, 0.4, 0.6), radius=0.35)
    nrrd.write(str(tmp_path / "raw.nrrd"), a.transpose(2, 1, 0).copy(), {"encoding": "raw"})
    nrrd.write(str(tmp_path / "gz.nrrd"), a.transpose(2, 1, 0).copy(), {"encoding": "gzip"})
    lazy = mspp.load(tmp_path / "raw.nrrd", lazy=True)
    assert isinstance(lazy.data, LazyArray) and "lazily" in lazy.meta["read"]
    eager = mspp.load(tmp_path / "raw.nrrd")
    r = make_renderer(size=(48, 48))
    for method in METHODS:
        kw = dict(tf=TF, method=method, slices=24, brick_size=16)
        assert np.abs(r.render(lazy, **kw).astype(int) - r.render(eager, **kw)).max() <= 1
    with pytest.raises(mspp.InputError, match="this nrrd file is not"):
        mspp.load(tmp_path / "gz.nrrd", lazy=True)
    out = tmp_path / "out.png"
    status = main(["render", str(tmp_path / "gz.nrrd"), "--lazy", "-o", str(out)])
    assert status == 2 and not out.exists()
