"""Multiscale preview: ``mspp pyramid`` writes OME-Zarr levels equal to NumPy block means (read
back through mspp's own reader, spacing keeping the box); the viewer state and the notebook
widget draw interaction frames from the coarse level and still frames from the full volume
(counted); ``mspp view`` finds the level of an OME-Zarr store or of a pyramid cached beside a
file; bad input is one error line, exit 2, nothing written."""

from __future__ import annotations

import numpy as np
import pytest

import mspp
from mspp.cli import main
from mspp.pyramid import level_dims, preview_level, preview_source, write_pyramid

pytest.importorskip("zarr")


def _block_mean(a, f):
    nz, ny, nx = (s // f for s in a.shape)
    return a[: nz * f, : ny * f, : nx * f].reshape(nz, f, ny, f, nx, f).mean(axis=(1, 3, 5))


def test_pyramid_levels_are_block_means(tmp_path, rng):
    a = rng.normal(size=(32, 24, 40)).astype(np.float32)
    v = mspp.Volume(a, spacing=(0.5, 1.0, 2.0), name="noise")
    dims = write_pyramid(v, tmp_path / "p.zarr", levels=3)
    assert dims == [(40, 24, 32), (20, 12, 16), (10, 6, 8)]
    assert level_dims(str(tmp_path / "p.zarr")) == dims
    for k in range(3):
        got = mspp.load(tmp_path / "p.zarr", level=k)
        np.testing.assert_allclose(got.data, _block_mean(a, 2**k), rtol=0, atol=1e-6)
        assert got.spacing == (0.5 * 2**k, 1.0 * 2**k, 2.0 * 2**k)
        np.testing.assert_allclose(got.extents, v.extents)
    u = rng.integers(0, 256, (16, 16, 16)).astype(np.uint8)
    write_pyramid(mspp.Volume(u), tmp_path / "u.zarr")  # 16 voxels: one level only
    assert level_dims(str(tmp_path / "u.zarr")) == [(16, 16, 16)]
    write_pyramid(mspp.Volume(u), tmp_path / "u.zarr", levels=2)  # replaced
    got = mspp.load(tmp_path / "u.zarr", level=1).data
    np.testing.assert_array_equal(got, np.rint(_block_mean(u.astype(np.float64), 2)))


def test_cli_pyramid_beside_the_input_and_the_preview_found(tmp_path, rng, capsys):
    a = rng.integers(0, 1000, (40, 36, 300)).astype(np.uint16)
    np.save(tmp_path / "v.npy", a)
    assert main(["pyramid", str(tmp_path / "v.npy")]) == 0
    out = tmp_path / "v.npy.pyramid.zarr"
    assert f"wrote {out} (4 levels: 300 x 36 x 40" in capsys.readouterr().out
    assert preview_level([(300, 36, 40), (150, 18, 20), (75, 9, 10)]) == 1
    assert preview_level([(600, 9, 9), (300, 5, 5), (150, 3, 3)]) == 2
    assert preview_level([(600, 9, 9)]) is None
    assert preview_source(str(tmp_path / "v.npy")) == (str(out), 1)
    assert preview_source(str(out)) == (str(out), 1)
    assert preview_source(str(out), level=3) is None  # nothing coarser than the coarsest
    np.save(tmp_path / "w.npy", a)
    assert preview_source(str(tmp_path / "w.npy")) is None  # no pyramid beside it


@pytest.mark.parametrize(
    "argv, message",
    [
        (["{d}/missing.npy"], "not found"),
        (["{d}/v.npy", "-o", "{d}/no/such/p.zarr"], "output folder does not exist"),
        (["{d}/v.npy", "--levels", "9"], "halve a 8 x 8 x 8 volume below one voxel"),
    ],
)
def test_pyramid_bad_input_one_line_nothing_written(tmp_path, capsys, argv, message):
    np.save(tmp_path / "v.npy", np.zeros((8, 8, 8), np.uint8))
    before = set(tmp_path.iterdir())
    assert main(["pyramid", *(x.format(d=tmp_path) for x in argv)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mspp: error:") and message in err[0], err
    assert set(tmp_path.iterdir()) == before


def _state(full, coarse):
    from mspp.viewer.state import ViewerState

    return ViewerState(
        frames=[full],
        tf=mspp.TransferFunction.preset("ct-bone"),
        camera=mspp.Camera(),
        light=mspp.DirectionalLight(),
        illumination=mspp.Illumination(),
        settings=mspp.RenderSettings(slices=32, light_size=64),
        previews=[coarse],
    )


def test_viewer_state_draws_interaction_frames_coarse_and_stills_full(rng):
    full = mspp.Volume(rng.integers(0, 200, (16, 16, 16)).astype(np.uint8), window=(0, 100))
    coarse = mspp.Volume(np.zeros((8, 8, 8), np.uint8), spacing=(2, 2, 2))
    s = _state(full, coarse)
    assert s.frame_volume(True).data is coarse.data
    assert s.frame_volume(True).window == (0, 100)  # the full volume's window
    assert s.frame_volume(False) is full
    assert s.levels_drawn == {"coarse": 2, "full": 1}
    s.previews = []
    assert s.frame_volume(True) is full and s.levels_drawn["full"] == 2


def test_notebook_previews_from_the_coarse_level(tmp_path, rng, gl):
    pytest.importorskip("jupyter_rfb")
    a = np.zeros((32, 32, 32), np.uint8)
    a[8:24, 8:24, 8:24] = 200
    write_pyramid(mspp.Volume(a), tmp_path / "p.zarr", levels=2)
    full = mspp.load(tmp_path / "p.zarr")
    coarse = mspp.load(tmp_path / "p.zarr", level=1)
    settings = mspp.RenderSettings(slices=32, light_size=64)
    v = mspp.Viewer(
        full, tf="ct-bone", size=(48, 48), settings=settings, overlays=(), preview=coarse
    )
    try:
        still = v.render_frame(preview=False)
        drag = v.render_frame(preview=True)
        assert v.state.levels_drawn == {"coarse": 1, "full": 1}
        assert v.preview_renderer is not None and v.preview_renderer.stats.slices < 32
        with mspp.Renderer(size=(48, 48), ctx=gl, settings=settings) as r:
            kw = dict(tf="ct-bone", window=full.effective_window)
            np.testing.assert_array_equal(still, r.render(full, **kw))
            ref = r.render(coarse, **kw, **{"slices": v.preview_renderer.stats.slices})
        assert np.abs(drag.astype(int) - ref).max() <= 1
    finally:
        v.close()


def test_mspp_view_drags_on_the_coarse_level(xvfb, tmp_path, rng):
    from .test_viewer import run_view

    a = np.zeros((40, 40, 600), np.uint8)  # a pyramid of 5 levels; level 2 is 150 x 10 x 10
    a[10:30, 10:30, 100:500] = 200
    np.save(tmp_path / "v.npy", a)
    assert main(["pyramid", str(tmp_path / "v.npy")]) == 0
    events = [
        {"type": "wait", "frames": 2},
        {"type": "drag", "from": [10, 10], "to": [60, 20], "steps": 4},
        {"type": "wait", "frames": 3},
        {"type": "stats", "path": "stats.json"},
    ]
    args = [tmp_path / "v.npy", "--slices", "32", "--size", "64x64", "--light-size", "64"]
    p = run_view(xvfb, args, events, tmp_path)
    assert p.returncode == 0, p.stderr
    import json

    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["levels_drawn"]["coarse"] == stats["rendered"]["interaction"] >= 3
    assert stats["levels_drawn"]["full"] == stats["rendered"]["still"] >= 2


def test_a_preview_of_another_box_is_refused(gl):
    full = mspp.Volume(np.zeros((16, 16, 16), np.uint8))
    with pytest.raises(mspp.InputError, match="is not a level of"):
        _state(full, mspp.Volume(np.zeros((8, 8, 4), np.uint8)))
    pytest.importorskip("jupyter_rfb")
    with pytest.raises(mspp.InputError, match="is not a level of"):
        mspp.Viewer(full, preview=np.zeros((4, 8, 8), np.uint8))


def test_lazy_array_pickles_without_its_chunk_cache(tmp_path, rng):
    import pickle

    from mspp.lazy import LazyArray

    a = rng.integers(0, 9, (8, 8, 8)).astype(np.uint8)
    lz = LazyArray(a, chunks=(4, 4, 4))
    lz.read((0, 0, 0), (8, 8, 8))
    assert lz._cached > 0
    back = pickle.loads(pickle.dumps(lz))
    assert back._cached == 0 and not back._cache
    np.testing.assert_array_equal(back.read((1, 2, 3), (7, 8, 8)), a[1:7, 2:8, 3:8])
