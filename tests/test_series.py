"""Time series (mspp.series): 4-D NIfTI, 4-D arrays (NumPy, dask, xarray), OME-Zarr with a t
axis and folders / globs of files give the right step count, order, values and time step; a
renderer given a new step each frame draws what a fresh renderer draws of that step; memory
stays flat over a long series; ``mspp render --series`` / ``mspp series`` / ``mspp info``, and
bad series (mixed dims or dtypes, a missing step) are one ``mspp: error:`` line, exit 2."""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np
import pytest

import mspp
from mspp.cli import main
from mspp.series import Series, load_series


@pytest.fixture
def steps(rng) -> np.ndarray:
    """Four steps [t][z][y][x] of a blob moving along x over a faint floor (int16)."""
    z, y, x = np.mgrid[0:10, 12:0:-1, 0:14]
    out = []
    for t in range(4):
        d2 = (x - 3 - 2.5 * t) ** 2 + (y - 6) ** 2 + (z - 5) ** 2
        out.append((900 * np.exp(-d2 / 8.0)).astype(np.int16) + (y < 2) * 200)
    return np.stack(out).astype(np.int16)


def _nifti(path, steps, dt=2.5):
    nib = pytest.importorskip("nibabel")
    # NIfTI stores x fastest: [x][y][z][t]; an identity affine is RAS, read back as LPS
    img = nib.Nifti1Image(np.ascontiguousarray(steps.transpose(3, 2, 1, 0)), np.eye(4))
    img.header.set_xyzt_units("mm", "sec")
    img.header["pixdim"][4] = dt
    nib.save(img, str(path))
    return path


@pytest.mark.parametrize("name", ["run.nii", "run.nii.gz"])
def test_4d_nifti_steps_in_order_with_the_time_step(tmp_path, steps, name):
    s = load_series(_nifti(tmp_path / name, steps))
    assert len(s) == 4 and s.time_step == 2.5 and s.time_unit == "s"
    assert s.describe() == "4 steps, every 2.5 s"
    lps = steps[:, :, ::-1, ::-1]  # RAS -> LPS flips x and y
    for k, v in enumerate(s):
        assert v.dims == (14, 12, 10) and np.array_equal(v.data, lps[k])
    assert np.array_equal(s[-1].data, lps[3])
    assert np.array_equal(mspp.load(tmp_path / name).data, lps[0])  # load: the first volume
    assert [v.meta["volumes"] for v in s[1:3]] == ["number 2 of 4", "number 3 of 4"]
    with pytest.raises(IndexError):
        s[4]


def test_arrays_dask_and_xarray(steps):
    s = load_series(steps, spacing=(1, 1, 2), time_step=0.5)
    assert len(s) == 4 and s.time_step == 0.5
    assert all(np.array_equal(v.data, steps[k]) for k, v in enumerate(s))
    assert s[2].spacing == (1.0, 1.0, 2.0)
    da = pytest.importorskip("dask.array")
    s = load_series(da.from_array(steps, chunks=(1, 5, 12, 14)))
    assert len(s) == 4 and np.array_equal(s[3].data, steps[3])
    xr = pytest.importorskip("xarray")
    arr = xr.DataArray(
        steps.transpose(1, 2, 3, 0),  # time last: it is found by its name
        dims=("z", "y", "x", "time"),
        coords={"time": [0.0, 0.2, 0.4, 0.6], "x": np.arange(14) * 0.5},
    )
    s = load_series(arr)
    assert len(s) == 4 and s.time_step == pytest.approx(0.2)
    assert np.array_equal(s[1].data, steps[1]) and s[1].spacing == (0.5, 1.0, 1.0)
    assert len(load_series(steps[0])) == 1  # a 3-D array: one step
    with pytest.raises(mspp.InputError, match="4-D"):
        load_series(np.zeros((2, 3, 4, 5, 6)))


def test_ome_zarr_t_axis_read_one_step_at_a_time(tmp_path, steps):
    zarr = pytest.importorskip("zarr")
    g = zarr.open_group(tmp_path / "t.zarr", mode="w", zarr_format=2)
    g.create_array("0", shape=steps.shape, chunks=(1, 5, 6, 7), dtype=steps.dtype)[:] = steps
    axes = [{"name": "t", "type": "time", "unit": "second"}] + [
        {"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"
    ]
    scale = [{"type": "scale", "scale": [3.0, 2.0, 1.0, 1.0]}]
    g.attrs["multiscales"] = [
        {
            "version": "0.4",
            "axes": axes,
            "datasets": [{"path": "0", "coordinateTransformations": scale}],
        }
    ]
    s = load_series(tmp_path / "t.zarr")
    assert len(s) == 4 and s.time_step == 3.0 and s.time_unit == "second"
    assert all(np.array_equal(v.data, steps[k]) for k, v in enumerate(s))
    assert s[0].spacing == (1.0, 1.0, 2.0)
    with pytest.raises(mspp.InputError, match="load_series"):
        mspp.load(tmp_path / "t.zarr")  # a single volume: the t axis is refused, saying why


def _files(folder, steps, names=None):
    folder.mkdir(exist_ok=True)
    names = names or [f"step_{k:03d}.npy" for k in range(len(steps))]
    for name, a in zip(names, steps, strict=True):
        np.save(folder / name, a)
    return folder


def test_folder_and_glob_sorted_by_number(tmp_path, steps):
    names = [f"s{k}.npy" for k in (8, 9, 10, 11)]  # by number, not by name (s10 < s8)
    folder = _files(tmp_path / "run", steps, names)
    for source in (folder, str(folder / "s*.npy")):
        s = load_series(source)
        assert len(s) == 4 and s.labels[0].endswith("s8.npy")
        assert all(np.array_equal(v.data, steps[k]) for k, v in enumerate(s))
    files = [str(folder / n) for n in reversed(names)]  # given one by one: their order
    assert np.array_equal(load_series(files)[0].data, steps[3])


@pytest.fixture
def own_renderer(gl):
    """Factory for renderers that make their own context, current once made (as ``mspp
    render --series`` makes one): the context a series' reader shares. The session's context
    need not be the current one after other tests made and released theirs. Released before
    make_renderer's (asked for after it), whose objects then live in the last one made."""
    made: list[mspp.Renderer] = []

    def make(size) -> mspp.Renderer:
        made.append(mspp.Renderer(size=size))
        return made[-1]

    yield make
    for r in reversed(made):
        r.release()


@pytest.mark.parametrize("occupancy", ["numpy", "gpu"])
def test_new_step_images_equal_a_fresh_renderer(make_renderer, steps, occupancy):
    s = load_series(steps).with_window((0, 1100))
    kw = dict(tf="ct-bone", method="mspp-fused", slices=48, slices_per_pass=8)
    player = make_renderer((40, 40))
    player.occupancy = occupancy  # the player's blocks on the GPU, the fresh ones' in NumPy
    played = [player.render(v, **kw) for v in s]
    again = player.render(s[1], **kw)
    for k, image in enumerate(played):
        fresh = make_renderer((40, 40)).render(s[k], **kw)
        assert np.array_equal(image, fresh), k
    assert np.array_equal(again, played[1])
    assert not np.array_equal(played[0], played[3])  # the steps differ


@pytest.mark.parametrize("kind", ["int16", "uint8", "float32 with NaN"])
def test_played_steps_drawn_from_staged_textures_equal_a_fresh_renderer(
    make_renderer, own_renderer, steps, kind
):
    """Played with a renderer, each next step is written into a spare texture by the
    series' reader thread (mspp.gpu.staging) and drawn from it: the images are a fresh
    renderer's."""
    data = {
        "int16": steps,
        "uint8": (steps // 5).astype(np.uint8),
        "float32 with NaN": steps.astype(np.float32),
    }[kind]
    if kind.endswith("NaN"):
        data[:, 0, 0, 0] = np.nan  # a masked (two-channel) texture
    window = (0, 1100) if kind != "uint8" else (0, 220)
    s = load_series(data).with_window(window)
    kw = dict(tf="ct-bone", method="mspp-fused", slices=48, slices_per_pass=8)
    player = own_renderer((40, 40))
    stager = player.stager()
    assert stager is not None  # an EGL context shares
    assert player.executor.flush is not None  # and flushes outside Python's lock
    played = [player.render(v, **kw) for v in s.playing(player)]
    assert stager.taken_steps == len(data) - 1  # all but step 0, read before any other
    for k, image in enumerate(played):
        fresh = make_renderer((40, 40)).render(s[k], **kw)
        assert np.array_equal(image, fresh), k
    assert not np.array_equal(played[0], played[3])  # the steps differ
    assert stager.wants_spare is False and stager._spare is None  # released after playback
    assert player.stats.volume_bytes == data[0].nbytes * (2 if kind.endswith("NaN") else 1)


@pytest.mark.parametrize("kind", ["uint8", "float32 with NaN"])
def test_staged_steps_written_in_pieces_equal_a_fresh_renderer(
    make_renderer, own_renderer, steps, kind, monkeypatch
):
    """The reader writes a step in pieces of whole z planes (TextureStager.CHUNK_BYTES: a
    draw of the renderer's waits for one piece at most): 3 planes a piece, the last of 1
    (10 planes), one and two channels; the images are a fresh renderer's."""
    from mspp.gpu.staging import TextureStager

    data = (steps // 5).astype(np.uint8) if kind == "uint8" else steps.astype(np.float32)
    if kind.endswith("NaN"):
        data[:, 0, 0, 0] = np.nan  # a masked (two-channel) texture
    channels = 2 if kind.endswith("NaN") else 1
    monkeypatch.setattr(TextureStager, "CHUNK_BYTES", 3 * data[0, 0].nbytes * channels + 1)
    s = load_series(data).with_window((0, 220) if kind == "uint8" else (0, 1100))
    kw = dict(tf="ct-bone", method="mspp-fused", slices=48, slices_per_pass=8)
    player = own_renderer((40, 40))
    played = [player.render(v, **kw) for v in s.playing(player)]
    assert player.stager().taken_steps == len(data) - 1
    fresh = make_renderer((40, 40))
    for k, image in enumerate(played):
        assert np.array_equal(image, fresh.render(s[k], **kw)), k


def test_staged_steps_handed_over_by_fences(make_renderer, own_renderer, steps, monkeypatch):
    """The reader's write and the renderer's frames are ordered by fences instead of glFinish:
    the renderer's context waits for the fence after each staged write before drawing with it,
    the reader's for the fence after the frames that drew with a spare before writing it
    again; every fence is deleted, and a played frame calls no glFinish."""
    import threading

    import moderngl

    finishes = []
    finish = moderngl.Context.finish
    monkeypatch.setattr(
        moderngl.Context, "finish", lambda self: (finishes.append(1), finish(self))[1]
    )
    s = load_series((steps // 5).astype(np.uint8)).with_window((0, 220))
    kw = dict(tf="ct-bone", method="mspp-fused", slices=32, slices_per_pass=8)
    r = own_renderer((32, 32))
    stager = r.stager()
    made, waited, deleted = [], [], []
    gl = dict(stager._gl)

    def fence_sync(*args):
        made.append(gl["glFenceSync"](*args))
        return made[-1]

    def wait_sync(fence, *args):
        waited.append((fence, threading.current_thread() is threading.main_thread()))
        return gl["glWaitSync"](fence, *args)

    stager._gl["glFenceSync"] = fence_sync
    stager._gl["glWaitSync"] = wait_sync
    stager._gl["glDeleteSync"] = lambda fence: (deleted.append(fence), gl["glDeleteSync"](fence))
    images = []
    for k, v in enumerate(s.playing(r)):
        if k == 1:
            finishes.clear()  # from the first played step on
        images.append(r.render(v, **kw))
    assert finishes == []
    assert stager.taken_steps == stager.staged_steps == len(s) - 1
    # a fence after each write and after the frames of each texture swapped out
    assert sorted(deleted) == sorted(made) and len(made) == 2 * stager.taken_steps
    by_renderer = [f for f, main in waited if main]
    by_reader = [f for f, main in waited if not main]
    assert len(by_renderer) == stager.taken_steps  # each staged write waited for once
    assert len(by_reader) == stager.staged_steps - 1  # each spare but the first, a new one
    fresh = make_renderer((32, 32))
    assert all(np.array_equal(a, fresh.render(s[k], **kw)) for k, a in enumerate(images))


def test_played_steps_occupancy_planned_by_the_reader(
    make_renderer, own_renderer, steps, monkeypatch
):
    """The reader thread also classifies a step's blocks for the last frame's transfer
    function (the frame finds them in its cache): after the first two steps the frame's
    thread computes none, and the images are still a fresh renderer's."""
    import threading

    import mspp.planner as planner

    where = []
    occupancy = planner.occupancy

    def counted(*args):
        where.append(threading.current_thread() is threading.main_thread())
        return occupancy(*args)

    monkeypatch.setattr(planner, "occupancy", counted)
    s = load_series(np.concatenate([steps, steps[::-1]])).with_window((0, 1100))
    kw = dict(tf="ct-bone", method="mspp-fused", slices=32, slices_per_pass=8)
    r = own_renderer((32, 32))
    images = [r.render(v, **kw) for v in s.playing(r)]
    assert sum(where) <= 2 and len(where) >= len(s)  # step 0 and perhaps step 1 on the main
    fresh = make_renderer((32, 32))
    assert all(np.array_equal(a, fresh.render(s[k], **kw)) for k, a in enumerate(images))


def test_playback_wrapping_round_stages_step_zero(make_renderer, own_renderer, steps, monkeypatch):
    """A player that wraps round (the viewer, the widget) has step 0 written into the spare
    texture while the last step is drawn, as any other step, its blocks computed by the
    reader and kept with step 0: the frame's thread uploads step 0 once (the first frame)
    and computes its blocks once; every image is a fresh renderer's."""
    import threading

    import mspp.renderer as renderer

    where = []
    blocks = renderer.block_min_max

    def counted(*args, **kwargs):
        where.append(threading.current_thread() is threading.main_thread())
        return blocks(*args, **kwargs)

    monkeypatch.setattr(renderer, "block_min_max", counted)
    s = load_series((steps // 5).astype(np.uint8)).with_window((0, 220))
    kw = dict(tf="ct-bone", method="mspp-fused", slices=32, slices_per_pass=8)
    r = own_renderer((32, 32))
    player = s.player(r)
    order = [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]
    try:
        images = [r.render(player.step(k), **kw) for k in order]
    finally:
        player.stop()
    assert r.stager().taken_steps == len(order) - 1  # all but the first frame's step 0
    assert sum(where) <= 1  # step 0's blocks on the frame's thread at the first frame only
    fresh = make_renderer((32, 32))
    want = [fresh.render(s[k], **kw) for k in range(4)]
    assert all(np.array_equal(a, want[k]) for k, a in zip(order, images, strict=True))
    assert not np.array_equal(want[0], want[2])


def test_playback_stopped_early_then_played_again(make_renderer, own_renderer, steps):
    """A player that stops mid-series (the reader waiting for a spare) ends at once, and the
    renderer plays again from its staged textures."""
    s = load_series(steps).with_window((0, 1100))
    kw = dict(tf="ct-bone", slices=24, slices_per_pass=8)
    r = own_renderer((24, 24))
    for k, v in enumerate(s.playing(r)):
        r.render(v, **kw)
        if k == 1:
            break
    images = [r.render(v, **kw) for v in s.playing(r)]
    fresh = make_renderer((24, 24))
    assert all(np.array_equal(a, fresh.render(s[k], **kw)) for k, a in enumerate(images))
    assert r.stager().taken_steps >= 3


def test_played_bricked_or_undrawn_steps_do_not_wait_for_a_spare(
    make_renderer, own_renderer, steps, monkeypatch
):
    """A bricked volume is not staged (the reader is told at once, images still a fresh
    renderer's); a player that stops drawing holds the reader at most TextureStager.WAIT."""
    from mspp.gpu.staging import TextureStager

    s = load_series(steps).with_window((0, 1100))
    kw = dict(tf="ct-bone", slices=24, slices_per_pass=8, brick_size=8)
    r = own_renderer((24, 24))
    images = [r.render(v, **kw) for v in s.playing(r)]
    assert r.stager().taken_steps == 0
    fresh = make_renderer((24, 24))
    assert all(np.array_equal(a, fresh.render(s[k], **kw)) for k, a in enumerate(images))
    monkeypatch.setattr(TextureStager, "WAIT", 0.2)
    assert len(list(s.playing(r))) == 4  # nothing drawn: no spare, each step's wait bounded


def test_steps_read_ahead_carry_their_empty_space_blocks(steps):
    """The background reader computes an integer step's blocks and range while the step
    before is drawn; they are what the renderer would compute."""
    from mspp.emptyspace import block_min_max

    ahead = [(k, v) for k, v in enumerate(load_series(steps)) if v._blocks is not None]
    assert [k for k, _ in ahead] == [1, 2, 3]  # step 0 is read before any other
    for k, v in ahead:
        lo, hi = block_min_max(steps[k])
        assert np.array_equal(v._blocks[0], lo) and np.array_equal(v._blocks[1], hi)
        assert v.value_range == (float(steps[k].min()), float(steps[k].max()))


def test_memory_flat_over_200_steps(make_renderer):
    """200 steps of a 32^3 series, read lazily: neither the series nor the renderer keeps
    them (Python allocations after 200 steps within 2 steps' bytes of those after 50, where
    keeping them would take 150 steps' bytes; one volume texture on the GPU)."""
    base = np.random.default_rng(5).integers(0, 255, (32, 32, 32), dtype=np.uint8)

    def read(k):  # a new array per step, as a reader makes one
        return mspp.Volume(np.roll(base, k, axis=2), window=(0, 255), name=f"step {k}")

    series = Series(200, read, name="rolled")
    r = make_renderer((16, 16))
    kw = dict(tf="grayscale", slices=16, slices_per_pass=8)
    tracemalloc.start()
    try:
        for k, v in enumerate(series):
            r.render(v, **kw)
            if k == 49:
                gc.collect()
                early = tracemalloc.get_traced_memory()[0]
        gc.collect()
        late = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert late - early < 2 * base.nbytes
    assert r.stats.volume_bytes == base.nbytes


def _dicom_phases(folder, steps, by: str, dt: float = 40.0, rng=None):
    """``steps`` written as DICOM phases told apart ``by`` a phase key (one series) or as one
    series a phase (``by="series"``), each with its trigger time; written last phase first."""
    from pydicom.uid import generate_uid

    from .volume_writers import write_dicom_series

    uid = generate_uid()
    for t in reversed(range(len(steps))):
        extra = {"TriggerTime": t * dt, "AcquisitionTime": f"1200{10 + t:02d}.0"}
        if by == "series":
            extra["SeriesNumber"] = t + 1
        elif by != "TriggerTime":
            extra[by] = t + 1
        write_dicom_series(
            folder,
            steps[t],
            intercept=-1024,
            series_uid=generate_uid() if by == "series" else uid,
            rng=rng,
            prefix=f"ph{(7 * t) % 5}{t}_",  # names that do not sort in phase order
            extra=extra,
        )
    return folder


@pytest.mark.parametrize(
    "by", ["TemporalPositionIdentifier", "TriggerTime", "AcquisitionNumber", "series"]
)
def test_dicom_phases_are_time_steps(tmp_path, steps, by, rng):
    """A DICOM folder of four temporal phases: four steps in phase order, each the phase's
    voxels, the time step from the trigger times (ms); mspp.load reads the first phase."""
    pytest.importorskip("pydicom")
    folder = _dicom_phases(tmp_path / "cine", steps, by, rng=rng)
    s = load_series(folder)
    assert len(s) == 4 and s.dims == (14, 12, 10)
    assert (s.time_step, s.time_unit) == (pytest.approx(40.0), "ms")
    for k, v in enumerate(s):
        assert np.array_equal(v.data, steps[k]), k
        assert v.meta["phase"].startswith(f"{k + 1} of 4")
    if by == "series":  # several series: mspp.load refuses them, saying what reads them
        with pytest.raises(mspp.InputError, match=r"mixes 4 DICOM series.*--series"):
            mspp.load(folder)
    else:  # one series: mspp.load reads its first phase
        first = mspp.load(folder)
        assert np.array_equal(first.data, steps[0]) and first.meta["phases"].startswith("4")


def test_one_phase_dicom_series_reads_each_file_twice_not_three_times(tmp_path, steps, rng):
    """A folder of one phase as a series (what ``mspp info`` and ``view`` open): its headers
    are read once, by the phase split, and its pixels once; the volume is mspp.load's."""
    pytest.importorskip("pydicom")
    from mspp.io import dicom

    from .volume_writers import write_dicom_series

    folder = tmp_path / "ct"
    write_dicom_series(folder, steps[1], rng=rng)
    reads = []
    real = dicom._dcmread

    def counting(path, **kw):  # the real reader, counted
        reads.append(path.name)
        return real(path, **kw)

    expected = mspp.load(folder)
    dicom._dcmread = counting
    try:
        s = load_series(folder)
        v = s[0]
    finally:
        dicom._dcmread = real
    assert len(s) == 1 and np.array_equal(v.data, expected.data)
    assert v.spacing == expected.spacing and v.meta == expected.meta
    files = sorted(p.name for p in folder.iterdir())
    assert sorted(set(reads)) == files and len(reads) == 2 * len(files)


def test_dicom_phases_time_from_acquisition_times(tmp_path, steps, rng):
    """Without trigger times the acquisition times (s) give the time step."""
    pytest.importorskip("pydicom")
    folder = _dicom_phases(tmp_path / "run", steps, "TemporalPositionIdentifier", rng=rng)
    import pydicom

    for f in folder.iterdir():
        ds = pydicom.dcmread(f)
        del ds.TriggerTime
        ds.save_as(f)
    s = load_series(folder)
    assert len(s) == 4 and (s.time_step, s.time_unit) == (pytest.approx(1.0), "s")


def test_cli_dicom_phases_info_render_and_uneven_phases(tmp_path, steps, capsys, gl, rng):
    pytest.importorskip("pydicom")
    imageio = pytest.importorskip("imageio.v3")
    folder = _dicom_phases(tmp_path / "cine", steps, "TemporalPositionIdentifier", rng=rng)
    assert main(["info", str(folder)]) == 0
    assert "4 steps, every 40 ms" in capsys.readouterr().out
    out = tmp_path / "cine.gif"
    argv = ["render", str(folder), "--series", "-o", str(out), "--size", "24x24"]
    assert main([*argv, "--slices", "16", "--window", "0,1100"]) == 0
    assert len(imageio.imread(out, index=None)) == 4
    capsys.readouterr()
    # a phase with a slice fewer: one error line, exit 2
    bad = _dicom_phases(tmp_path / "bad", steps, "TemporalPositionIdentifier", rng=rng)
    import pydicom

    last = [f for f in bad.iterdir() if pydicom.dcmread(f).TemporalPositionIdentifier == 3]
    last[0].unlink()
    for command in (["info", str(bad)], ["render", str(bad), "--series", "-o", str(out)]):
        _err(capsys, command, "phases (by TemporalPositionIdentifier) have different slice")


def _err(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mspp: error:") and match in err[0], err


def test_cli_render_series_info_and_alias(tmp_path, steps, capsys, gl):
    imageio = pytest.importorskip("imageio.v3")
    nii = _nifti(tmp_path / "run.nii.gz", steps)
    out = tmp_path / "run.gif"
    common = ["--size", "32x32", "--slices", "24", "--window", "0,1100"]
    assert main(["render", str(nii), "--series", "-o", str(out), "--fps", "5", *common]) == 0
    frames = imageio.imread(out, index=None)
    assert frames.shape[0] == 4
    folder = _files(tmp_path / "files", steps[:, :, ::-1, ::-1])  # the same steps as files
    alias = tmp_path / "alias.gif"
    assert main(["series", str(folder), "-o", str(alias), "--fps", "5", *common]) == 0
    assert np.array_equal(imageio.imread(alias, index=None), frames)
    capsys.readouterr()
    assert main(["info", str(nii)]) == 0
    assert "4 steps, every 2.5 s" in capsys.readouterr().out
    assert main(["info", str(folder)]) == 0
    assert "4 steps, time step not given" in capsys.readouterr().out


def test_bad_series_one_error_line(tmp_path, steps, capsys, gl):
    common = ["--size", "16x16", "--slices", "16"]
    mixed = _files(tmp_path / "mixed", [steps[0], steps[1][:, :, :7], steps[2]])
    out = tmp_path / "o.gif"
    _err(capsys, ["render", str(mixed), "--series", "-o", str(out), *common], "same dims")
    assert not out.exists()
    typed = _files(tmp_path / "typed", [steps[0], steps[1].astype(np.float32)])
    _err(capsys, ["series", str(typed), "-o", str(out), *common], "same dims and type")
    gap = _files(tmp_path / "gap", steps[:3], ["t_000.npy", "t_001.npy", "t_003.npy"])
    _err(capsys, ["render", str(gap), "--series", "-o", str(out), *common], "step is missing")
    _err(capsys, ["render", str(tmp_path / "none*.npy"), "--series", "-o", str(out)], "no files")
    _err(capsys, ["render", str(gap), "--series", "--turntable", "4", "-o", str(out)], "--series")
    assert not out.exists() and not list(tmp_path.glob(".mspp-*"))


def test_bench_series_quick(tmp_path, datasets, capsys):
    """``mspp bench --table series --quick``: both series timed, the table and CSV written
    (no time asserted)."""
    import csv

    engine = str(datasets / "engine.nrrd")
    argv = ["bench", "--table", "series", "--quick", "--datasets", engine, "-o", str(tmp_path)]
    assert main(argv) == 0
    rows = list(csv.DictReader((tmp_path / "quick-series.csv").open()))
    assert [r["series"] for r in rows] == ["Engine", "synthetic 40^3"]
    assert rows[0]["dims"] == "256x256x128"
    assert all(float(r[k]) > 0 for r in rows for k in ("same_ms", "new_ms", "upload_ms"))
    assert all(
        float(r[k]) >= 0 for r in rows for k in ("same_main_queued_ms", "played_main_queued_ms")
    )
    text = (tmp_path / "quick-series.md").read_text()
    assert "| Engine | 256x256x128 |" in text
    assert main(["bench", "--table", "series", "--workers", "2"]) == 2
    assert "takes no --workers" in capsys.readouterr().err


def test_playback_rate_quality_and_steps_per_second():
    from mspp.viewer.series import Playback

    pb = Playback(rate=10.0)
    assert pb.due(0.0) and pb.steps_per_second() is None and not pb.behind
    pb.stepped(0.0)
    assert not pb.due(0.05) and pb.due(0.1)
    for k in range(1, 5):
        pb.stepped(0.1 * k)
    assert pb.steps_per_second() == pytest.approx(10.0)
    pb.rendered(150.0, preview=False)  # a full-quality frame slower than a step: behind
    assert pb.behind
    pb.rendered(10.0, preview=True)  # a preview's time says nothing of the full quality
    assert pb.behind
    pb.rate = 5.0  # slower: 200 ms a step, the full quality keeps up
    assert not pb.behind
    pb.stop()
    assert pb.steps_per_second() is None and pb.due(0.0)
    with pytest.raises(mspp.InputError, match="play rate"):
        Playback(rate=0)


def test_notebook_widget_plays_a_series(steps, make_renderer):
    """``mspp.Viewer`` of a 4-D array: step 0 until played; play() advances on the first draw
    (a step is due) and not on the next (at 0.5 steps/s the next is 2 s later), and each frame
    is the offscreen render of the step shown."""
    pytest.importorskip("jupyter_rfb", reason="the notebook extra: pip install 'mspp[notebook]'")
    settings = mspp.RenderSettings(slices=24, light_size=32)
    v = mspp.Viewer(
        steps, tf="ct-bone", window=(0, 1100), size=(40, 40), settings=settings, overlays=()
    )
    try:
        r = make_renderer((40, 40), settings=settings)

        def ref(k):
            return r.render(mspp.Volume(steps[k], window=(0, 1100)), tf="ct-bone")

        assert len(v.state.frames) == 4 and np.array_equal(v.get_frame(), ref(0))
        v.play(0.5)
        assert np.array_equal(v.get_frame(), ref(1)) and v.state.frame == 1
        assert np.array_equal(v.get_frame(), ref(1)) and v.state.frame == 1
        v.pause()
        v.set("frame", 3)
        assert np.array_equal(v.get_frame(), ref(3)) and v.steps_per_second is None
        with pytest.raises(mspp.InputError, match="play rate"):
            v.play(500)
    finally:
        v.close()


def test_notebook_widget_plays_a_series_from_staged_textures(steps, make_renderer):
    """The widget playing a series draws each next step from the texture the series' reader
    wrote it into (its renderer's context is EGL's, so it shares); a step read afresh (step
    0, kept; a jump with the frame slider, forward or back) is uploaded instead, and every
    frame is a fresh renderer's render of the step shown."""
    pytest.importorskip("jupyter_rfb", reason="the notebook extra: pip install 'mspp[notebook]'")
    settings = mspp.RenderSettings(slices=24, light_size=32)
    data = np.concatenate([steps, steps[::-1] + 7])  # 8 steps
    v = mspp.Viewer(
        data, tf="ct-bone", window=(0, 1100), size=(40, 40), settings=settings, overlays=()
    )
    try:

        def ref(k):
            fresh = make_renderer((40, 40), settings=settings)
            return fresh.render(mspp.Volume(data[k], window=(0, 1100)), tf="ct-bone")

        stager = v.renderer.stager()
        assert stager is not None
        v.playback.due = lambda now: True  # a step is due at every draw
        v.play(0.5)  # slow: full-quality frames keep up
        shown = []
        for _ in range(5):
            image = v.get_frame().copy()  # advances a step, then draws it
            shown.append((v.state.frame, image))
        v.set("frame", 6)  # a jump: step 7 is next, not the step staged (step 6)
        for _ in range(4):
            image = v.get_frame().copy()  # advances a step, then draws it
            shown.append((v.state.frame, image))
        v.set("frame", 0)  # back: step 1 is next, step 3 was staged
        for _ in range(2):
            image = v.get_frame().copy()
            shown.append((v.state.frame, image))
        frames = [k for k, _ in shown]
        assert frames == [1, 2, 3, 4, 5, 7, 0, 1, 2, 1, 2]
        # taken: 2, 3, 4, 5 (each staged while the one before was drawn), 0 after 7
        # (playback wraps round), 1 and 2 after 0, 2 after 1; step 1 (the first played),
        # 7 and 1 (after the jumps) are uploaded
        assert stager.taken_steps == 8
        for k, image in shown:
            assert np.array_equal(image, ref(k)), k
        v.pause()
        assert np.array_equal(v.get_frame(), ref(2))
        assert v._player is None and stager._spare is None and stager._staged is None
    finally:
        v.close()


def test_dicom_phases_of_unsigned_values_share_one_type(tmp_path, steps, rng):
    """16-bit unsigned phases, one with values beyond int16's and one without, are steps of one
    type (the range BitsStored allows picks it, not each phase's own values): a series, not
    two dtypes refused as mixed."""
    pytest.importorskip("pydicom")
    from pydicom.uid import generate_uid

    from .volume_writers import write_dicom_series

    folder, uid = tmp_path / "mr", generate_uid()
    low = np.abs(steps[0]).astype(np.int64)
    for t, a in enumerate((low, low + 40000)):
        extra = {"TemporalPositionIdentifier": t + 1, "TriggerTime": 50.0 * t}
        write_dicom_series(
            folder,
            a,
            intercept=0,
            series_uid=uid,
            rng=rng,
            prefix=f"p{t}_",
            extra=extra,
            stored="<u2",
        )
    s = load_series(folder)
    assert len(s) == 2
    first, second = s[0], s[1]
    assert first.data.dtype == second.data.dtype == np.uint16
    assert np.array_equal(first.data, low) and np.array_equal(second.data, low + 40000)
