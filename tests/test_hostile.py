"""Hostile input, second pass (issue 12): paths that are not files, outputs that cannot be
written, values at the ends of their type, deeply nested JSON, spacings that cannot be used,
constant volumes, and NumPy's own warnings. Every case ends in one ``mspp: error:`` line and
exit 2, or one ``mspp: warning:`` line and a correct result; never a traceback or a hang."""

from __future__ import annotations

import math
import os
import signal
import warnings

import nrrd
import numpy as np
import pytest

import mspp
from mspp import Camera, TransferFunction, Volume
from mspp.cli import main
from mspp.errors import MsppWarning

RAMP_TF = TransferFunction(color=((0, 0, 0, 0), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))
SMALL = ["--size", "32x32", "--slices", "16"]


def _mspp(capsys, *argv) -> tuple[int, list[str], str]:
    """Run the CLI with NumPy's RuntimeWarnings as errors: (status, stderr lines, stdout)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err.strip().splitlines(), out


def _one_error(capsys, *argv) -> str:
    code, lines, _ = _mspp(capsys, *argv)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("mspp: error:"), lines
    return lines[0]


@pytest.fixture
def alarm():
    """Fail a test that blocks (opening a FIFO waits for a writer) instead of hanging."""

    def expired(*_):
        raise TimeoutError("blocked")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _write(path, a, **header):
    nrrd.write(str(path), a, {"encoding": "raw", **header}, index_order="C")
    return path


# -- 1. paths that are not regular files -----------------------------------------------------


@pytest.mark.parametrize("command", ["info", "render"])
def test_a_fifo_is_refused_without_opening_it(tmp_path, capsys, alarm, command):
    fifo = tmp_path / "f.nrrd"
    os.mkfifo(fifo)
    out = tmp_path / "out.png"
    extra = ["-o", out] if command == "render" else []
    assert "FIFO" in _one_error(capsys, command, fifo, *extra)
    assert "FIFO" in _one_error(capsys, command, fifo, "--format", "nrrd", *extra)
    assert "character device" in _one_error(capsys, command, "/dev/zero", *extra)
    assert not out.exists()


def test_a_fifo_transfer_function_is_refused(tmp_path, capsys, alarm):
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    fifo = tmp_path / "tf.json"
    os.mkfifo(fifo)
    out = tmp_path / "out.png"
    assert "FIFO" in _one_error(capsys, "render", src, "-o", out, "--tf", fifo)
    assert not out.exists()


# -- 2. an output that is a directory --------------------------------------------------------


def test_an_output_that_is_a_directory_is_refused_before_rendering(tmp_path, capsys):
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    (tmp_path / "d.png").mkdir()
    (tmp_path / "d.gif").mkdir()
    line = _one_error(capsys, "render", src, "-o", tmp_path / "d.png", *SMALL)
    assert "is a directory" in line
    line = _one_error(capsys, "render", src, "-o", tmp_path / "d.gif", "--turntable", "2", *SMALL)
    assert "is a directory" in line
    assert "is a directory" in _one_error(capsys, "info", src, "--histogram", tmp_path / "d.png")
    assert not list(tmp_path.glob(".mspp-*"))


def test_a_failed_write_leaves_no_file(tmp_path):
    from mspp.errors import MsppError
    from mspp.output import save_image

    with pytest.raises(MsppError, match="cannot write"):
        save_image(np.zeros((2, 2, 3), np.uint8), tmp_path / "nope" / "x.png")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(MsppError, match="cannot write"):
        save_image(np.zeros((2, 2, 3), np.uint8), tmp_path / "d.png")
    assert not list(tmp_path.glob(".mspp-*"))


# -- 3. values at the ends of their type -----------------------------------------------------

EDGES = [("float16", 60000.0), ("float32", 2e38), ("float64", 1e308)]


@pytest.mark.parametrize("dtype,top", EDGES, ids=[d for d, _ in EDGES])
def test_info_and_render_at_the_ends_of_the_type(tmp_path, capsys, dtype, top):
    a = np.linspace(-1, 1, 64).reshape(4, 4, 4) * top
    np.save(tmp_path / "v.npy", a.astype(dtype))
    code, lines, out = _mspp(capsys, "info", tmp_path / "v.npy")
    assert code == 0 and lines == []
    lo, hi = float(a.astype(dtype).min()), float(a.astype(dtype).max())
    assert f"value range       {lo:g} .. {hi:g}" in out
    v = mspp.load(tmp_path / "v.npy")
    wlo, whi = v.suggested_window()
    assert lo <= wlo < whi <= hi
    counts, edges = mspp.info.histogram(v, 16)
    assert counts.sum() == 64 and edges[0] == lo and edges[-1] == hi and np.all(counts == 4)
    code, lines, _ = _mspp(capsys, "render", tmp_path / "v.npy", "-o", tmp_path / "o.png", *SMALL)
    assert code == 0 and lines == []


@pytest.mark.parametrize("dtype,top", EDGES, ids=[d for d, _ in EDGES])
def test_every_level_of_a_ramp_at_the_ends_of_the_type_reaches_the_image(make_renderer, dtype, top):
    """16 values from -top to top, a window half a step wider: an orthographic MIP shows
    column i at s = (i + 1/2) / 16, as for any other range (float64 used to be clipped to
    float32's range, float32's value map to underflow)."""
    step = top / 7.5
    values = (np.linspace(-1, 1, 16) * top).astype(dtype)
    a = np.broadcast_to(values, (4, 16, 16))
    window = (float(values[0]) - step / 2, float(values[-1]) + step / 2)
    v = Volume(a, window=window)
    half = math.tan(math.radians(15))
    camera = Camera(projection="orthographic", fov=30, distance=0.5 / half, azimuth=0, elevation=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        img = make_renderer((16, 16)).render(
            v, tf=RAMP_TF, method="mip", camera=camera, slices=8, skip_empty=True
        )
    expected = np.round((np.arange(16) + 0.5) / 16 * 255)
    assert np.abs(img[8, :, 0] - expected).max() <= 1


# -- 5. deeply nested JSON -------------------------------------------------------------------


def test_deeply_nested_json_is_one_error(tmp_path, capsys):
    from mspp.errors import InputError
    from mspp.viewer.script import load_script

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    line = _one_error(capsys, "render", src, "-o", tmp_path / "o.png", "--tf", deep)
    assert "nested too deeply" in line
    with pytest.raises(InputError, match="nested too deeply"):
        load_script(deep)
    car = tmp_path / "r.raw"
    car.write_bytes(bytes(8))
    (tmp_path / "r.raw.json").write_text('{"dims": ' + "[" * 100000 + "]" * 100000 + "}")
    assert "nested too deeply" in _one_error(capsys, "info", car)


# -- 6. spacings that cannot be used ---------------------------------------------------------

SPACINGS = [
    ("nan 1 2", (1, 1, 2), "x nan is not a spacing"),
    ("0 1 2", (1, 1, 2), "x 0 is not a spacing"),
    ("1 inf 2", (1, 1, 2), "y inf is not a spacing"),
    ("1e-300 1 1", (1, 1, 1), "x 1e-300 makes a box of aspect over 1e+06"),
    ("1 1 1e12", (1, 1, 1), "z 1e+12 makes a box of aspect over 1e+06"),
    ("nan nan nan", (1, 1, 1), "z nan is not a spacing"),
]


def _nrrd_spacings(tmp_path, text, a):
    p = tmp_path / "s.nrrd"
    head = f"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\nspacings: {text}\nencoding: raw\n\n"
    p.write_bytes(head.encode() + a.tobytes())
    return p


@pytest.mark.parametrize("text,spacing,why", SPACINGS, ids=[t for t, _, _ in SPACINGS])
def test_unusable_nrrd_spacings_keep_the_valid_axes_and_say_so(
    tmp_path, capsys, text, spacing, why
):
    a = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    p = _nrrd_spacings(tmp_path, text, a)
    with pytest.warns(MsppWarning, match="spacing") as record:
        v = mspp.load(p)
    assert len(record) == 1 and why in str(record[0].message)
    assert v.spacing == spacing and np.array_equal(v.data, a)
    assert why in v.meta["spacing"]
    code, lines, out = _mspp(capsys, "info", p)
    assert code == 0 and len(lines) == 1 and lines[0].startswith("mspp: warning:")
    assert why in lines[0] and why in out


def test_a_negative_nrrd_spacing_flips_its_axis_and_says_so(tmp_path):
    a = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    with pytest.warns(MsppWarning, match="x flipped"):
        v = mspp.load(_nrrd_spacings(tmp_path, "-0.5 1 2", a))
    assert v.spacing == (0.5, 1, 2) and np.array_equal(v.data, a[:, :, ::-1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = mspp.load(_nrrd_spacings(tmp_path, "0.5 1 2", a))
    assert v.spacing == (0.5, 1, 2) and "spacing" not in v.meta


def test_zero_space_direction_is_repaired_and_said(tmp_path):
    p = tmp_path / "d.nrrd"
    head = (
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\nspace: left-posterior-superior\n"
        "space directions: (0,0,0) (0,1,0) (0,0,2)\nencoding: raw\n\n"
    )
    p.write_bytes(head.encode() + bytes(24))
    with pytest.warns(MsppWarning, match="x 0 is not a spacing"):
        v = mspp.load(p)
    assert v.spacing == (1, 1, 2)


# -- 7. constant and one-voxel volumes -------------------------------------------------------


@pytest.mark.parametrize("shape", [(6, 6, 6), (1, 1, 1)], ids=["constant", "one voxel"])
@pytest.mark.parametrize("window", [[], ["--window", "auto"], ["--window", "full"]], ids=str)
def test_constant_volumes_show_by_default(tmp_path, capsys, shape, window):
    from PIL import Image

    src = _write(tmp_path / "c.nrrd", np.full(shape, 7, np.uint8))
    out = tmp_path / "c.png"
    args = ["--background", "0,0,0", *window]
    code, lines, _ = _mspp(capsys, "render", src, "-o", out, *SMALL, *args)
    assert code == 0 and lines == []
    assert np.asarray(Image.open(out))[..., :3].max() > 40  # the box, not the background


def test_a_constant_volume_under_a_transfer_function_opaque_only_low_shows(tmp_path, capsys):
    from PIL import Image

    src = _write(tmp_path / "c.nrrd", np.full((6, 6, 6), 7, np.uint8))
    tf = tmp_path / "low.json"
    mspp.save_tf(
        TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0.5), (0.3, 0), (1, 0))),
        tf,
    )
    out = tmp_path / "c.png"
    code, lines, _ = _mspp(
        capsys, "render", src, "-o", out, *SMALL, "--tf", tf, "--background", "0,0,0"
    )
    assert code == 0 and lines == []
    assert np.asarray(Image.open(out))[..., :3].max() > 40
    # a window that gives the value no opacity: drawn, but said
    code, lines, _ = _mspp(capsys, "render", src, "-o", out, *SMALL, "--window", "0,100")
    assert code == 0 and len(lines) == 1 and "no opacity" in lines[0]


# -- 8. NumPy's warnings: none; mspp's own instead -------------------------------------------


def test_all_nan_and_all_inf_volumes_say_so(tmp_path, capsys):
    for name, fill in (("nan", np.nan), ("inf", np.inf)):
        src = _write(tmp_path / f"{name}.nrrd", np.full((4, 4, 4), fill, np.float32))
        code, lines, out = _mspp(capsys, "info", src)
        assert code == 0 and lines == []
        assert "every voxel is NaN or Inf" in out and "0 .. 1" not in out
        code, lines, _ = _mspp(capsys, "render", src, "-o", tmp_path / "o.png", *SMALL)
        assert code == 0 and len(lines) == 1 and "every voxel is NaN or Inf" in lines[0]
    v = Volume(np.full((2, 2, 2), np.nan, np.float32))
    assert not v.has_finite_values and Volume(np.zeros((2, 2, 2))).has_finite_values


def test_huge_float64_values_and_a_far_light_give_no_numpy_warning(tmp_path, capsys):
    a = np.linspace(0, 1, 64).reshape(4, 4, 4) * 1e300
    src = _write(tmp_path / "big.nrrd", a)
    code, lines, out = _mspp(capsys, "info", src)
    assert code == 0 and lines == [] and "scaled by 2**" in out
    code, lines, _ = _mspp(capsys, "render", src, "-o", tmp_path / "o.png", *SMALL)
    assert code == 0 and lines == []
    far = ["--light-pos", "1e300,1e300,1e300"]
    code, lines, _ = _mspp(capsys, "render", src, "-o", tmp_path / "o.png", *SMALL, *far)
    assert code == 0 and len(lines) == 1 and "directional light" in lines[0]
    code, lines, _ = _mspp(
        capsys, "render", src, "-o", tmp_path / "o.png", *SMALL, "--light-dir", "1e300,-1e300,1"
    )
    assert code == 0 and lines == []
    with pytest.raises(mspp.InputError, match="directional light"):
        mspp.PointLight(position=(1e7, 0, 0))


# -- 4. decompression bombs ------------------------------------------------------------------


def _bomb(path, n: int, encoding="gzip", dtype="uint8") -> None:
    """A small NRRD of zeros that decodes to n^3 voxels (512^3 uint8: 128 MiB from 128 KB)."""
    import bz2
    import zlib

    head = (
        f"NRRD0004\ntype: {dtype}\ndimension: 3\nsizes: {n} {n} {n}\nspacings: 1 2 3\n"
        f"encoding: {encoding}\n\n"
    ).encode()
    c = zlib.compressobj(9, zlib.DEFLATED, 31) if encoding == "gzip" else bz2.BZ2Compressor(9)
    plane = bytes(n * n * np.dtype(dtype).itemsize)
    path.write_bytes(head + b"".join(c.compress(plane) for _ in range(n)) + c.flush())


def _peak(fn):
    import tracemalloc

    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_gzip_bomb_decodes_into_the_budget_while_it_is_read(tmp_path):
    """512^3 zeros from 128 KB: with a 16 MiB budget the decoder downsamples as it goes and
    never holds more than the 16 MiB result and a few buffers (the old reader held the whole
    128 MiB twice); without a budget the result is the whole array, held once."""
    p = tmp_path / "bomb.nrrd"
    _bomb(p, 512)
    with pytest.warns(MsppWarning, match="downsampled by 2 to 256 x 256 x 256"):
        v, peak = _peak(lambda: mspp.load(p, max_bytes=16 * 2**20))
    assert v.dims == (256, 256, 256) and v.spacing == (2, 4, 6) and not v.data.any()
    assert "while decoding" in v.meta["downsampled"]
    assert peak < 16 * 2**20 + 12 * 2**20  # the result, a 2 MiB piece and the row buffers
    v, peak = _peak(lambda: mspp.load(p))
    assert v.dims == (512, 512, 512) and peak < 1.2 * 128 * 2**20


def test_max_size_bounds_decoding_too(tmp_path):
    p = tmp_path / "bomb.nrrd"
    _bomb(p, 256, dtype="int16")
    with pytest.warns(MsppWarning, match="downsampled by 4 to 64 x 64 x 64"):
        v, peak = _peak(lambda: mspp.load(p, max_size=64))
    assert v.dims == (64, 64, 64) and v.data.dtype == np.int16
    assert peak < 16 * 2**20  # not the 32 MiB the whole volume needs


@pytest.mark.parametrize("encoding", ["gzip", "bzip2"])
@pytest.mark.parametrize("dtype", ["int16", "float32"])
def test_streamed_decoding_equals_decoding_then_downsampling(tmp_path, rng, encoding, dtype):
    from mspp.resample import downsample

    a = rng.integers(0, 4000, (19, 23, 29)).astype(dtype)
    if dtype == "float32":
        a[a > 3900] = np.nan
    p = tmp_path / "g.nrrd"
    nrrd.write(str(p), a, {"encoding": encoding, "spacings": [1, 2, 3]}, index_order="C")
    whole = mspp.load(p)
    assert np.array_equal(whole.data, a, equal_nan=True)
    with pytest.warns(MsppWarning, match="downsampled by 3"):
        v = mspp.load(p, max_size=10)
    ref = downsample(whole, (3, 3, 3))
    assert np.array_equal(v.data, ref.data, equal_nan=True) and v.spacing == ref.spacing


def test_the_cli_bounds_a_bomb_under_a_memory_limit(tmp_path):
    """``mspp info`` on 250 MiB of zeros (250 KB of gzip) in a process whose address space is
    limited to 400 MiB: the default budget (half the limit) makes it downsample while it
    reads (the old reader ran out of memory holding the array twice)."""
    import resource
    import subprocess
    import sys

    p = tmp_path / "bomb.nrrd"
    _bomb(p, 640)
    limit = 400 * 2**20

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    run = subprocess.run(
        [sys.executable, "-m", "mspp.cli", "info", str(p)],
        preexec_fn=cap,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert run.returncode == 0, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "downsampled by 2 to 320 x 320 x 320" in lines[0]
    assert "dims (x, y, z)    320 x 320 x 320" in run.stdout
