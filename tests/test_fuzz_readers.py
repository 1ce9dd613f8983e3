"""Fuzzing the readers (hypothesis): random bytes behind each format's magic, and real headers
with bytes flipped, numbers replaced by extreme ones, or the file cut short. Only mspp's own
error type may escape, and no input may make a reader allocate more than a few times what the
file could hold (traced with tracemalloc, which sees NumPy's buffers)."""

from __future__ import annotations

import math
import os
import re
import tempfile
import tracemalloc
import warnings
from pathlib import Path

import nibabel as nib
import numpy as np
import pytest
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from .volume_writers import write_dicom_series, write_legacy_vtk, write_vti

import mspp
from mspp import Volume
from mspp.errors import MsppError

# Third-party parsers warn about the garbage they are fed; that is expected here.
pytestmark = pytest.mark.filterwarnings("ignore")

FUZZ = settings(
    max_examples=int(os.environ.get("MSPP_FUZZ_EXAMPLES", "150")),
    deadline=None,
    derandomize=os.environ.get("MSPP_FUZZ_RANDOM") is None,  # same examples every run
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

MAGIC = {
    "x.nrrd": b"NRRD0004\n",
    "x.vtk": b"# vtk DataFile Version 3.0\n",
    "x.slc": b"11111\n",
    "x.vti": b'<?xml version="1.0"?><VTKFile type="ImageData" ',
    "x.nii": b"",
    "x.tif": b"II*\x00",
    "x.npy": b"\x93NUMPY\x01\x00",
    "x.dcm": b"\0" * 128 + b"DICM",
    "x.raw": b"",
}


def _seeds() -> dict[str, bytes]:
    """Small real files of every format, written once."""
    rng = np.random.default_rng(7)
    a = rng.integers(0, 200, (3, 4, 5)).astype(np.uint8)
    out = {}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        import nrrd

        for enc in ("raw", "gzip"):
            nrrd.write(str(d / "s.nrrd"), a, {"encoding": enc}, index_order="C")
            out[f"nrrd-{enc}.nrrd"] = (d / "s.nrrd").read_bytes()
        for mode in ("ascii", "binary-zlib", "appended-raw", "appended-zlib"):
            write_vti(d / "s.vti", a.astype(np.int16), mode)
            out[f"vti-{mode}.vti"] = (d / "s.vti").read_bytes()
        write_legacy_vtk(d / "s.vtk", a, binary=True)
        out["legacy.vtk"] = (d / "s.vtk").read_bytes()
        from .volume_writers import write_slc

        write_slc(d / "s.slc", a, compressed=True)
        out["rle.slc"] = (d / "s.slc").read_bytes()
        nib.save(nib.Nifti1Image(a, np.eye(4)), d / "s.nii")
        out["s.nii"] = (d / "s.nii").read_bytes()
        nib.save(nib.Nifti1Image(a, np.eye(4)), d / "s.nii.gz")
        out["s.nii.gz"] = (d / "s.nii.gz").read_bytes()
        tifffile.imwrite(d / "s.tif", a, photometric="minisblack")
        out["s.tif"] = (d / "s.tif").read_bytes()
        np.save(d / "s.npy", a)
        out["s.npy"] = (d / "s.npy").read_bytes()
        np.savez_compressed(d / "s.npz", v=a)
        out["s.npz"] = (d / "s.npz").read_bytes()
        (p,) = write_dicom_series(d / "dcm", a[:1].astype(np.int16))
        out["s.dcm"] = p.read_bytes()
    return out


SEEDS = _seeds()


def _warm_up() -> None:
    """Read every seed once, so the lazy imports inside pydicom, nibabel and tifffile are not
    counted as a reader's memory."""
    with tempfile.TemporaryDirectory() as d:
        for name, content in SEEDS.items():
            (Path(d) / name).write_bytes(content)
            try:
                mspp.load(Path(d) / name)
            except MsppError:
                pass


_warm_up()
EXTREME = [0, 1, 2, 3, 7, 255, 65535, 2**31 - 1, 2**31, 2**32 + 1, 2**63, 10**12, 10**30]


def _check(name: str, content: bytes, options=None) -> None:
    """Load ``content`` as file ``name``: a Volume or an MsppError, and bounded memory."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / name
        path.write_bytes(content)
        tracemalloc.start()
        try:
            v = mspp.load(path, options)
            assert isinstance(v, mspp.Volume)
        except MsppError:
            pass
        finally:
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
    # what a few decompressed copies of the file could need, plus the parsers' own state
    assert peak < 32 * 2**20 + 8 * 1100 * len(content)


@pytest.mark.parametrize("name", list(MAGIC))
@FUZZ
@given(data=st.binary(max_size=2048))
def test_random_bytes_behind_magic(name, data):
    _check(name, MAGIC[name] + data)


@pytest.mark.parametrize("seed", list(SEEDS))
@FUZZ
@given(
    flips=st.lists(st.tuples(st.integers(0, 10**9), st.integers(0, 255)), max_size=6),
    cut=st.one_of(st.none(), st.integers(0, 10**9)),
)
def test_mutated_real_files(seed, flips, cut):
    content = bytearray(SEEDS[seed])
    head = min(len(content), 700)  # mostly headers
    for pos, byte in flips:
        content[pos % head] = byte
    if cut is not None:
        content = content[: cut % (len(content) + 1)]
    _check(seed, bytes(content))


TEXT_SEEDS = [s for s in SEEDS if s.split(".")[-1] in ("nrrd", "vtk", "slc", "vti")]


@pytest.mark.parametrize("seed", TEXT_SEEDS)
@FUZZ
@given(
    picks=st.lists(
        st.tuples(st.integers(0, 10**6), st.sampled_from(EXTREME), st.booleans()),
        min_size=1,
        max_size=4,
    )
)
def test_header_numbers_replaced_by_extremes(seed, picks):
    content = SEEDS[seed]
    head, body = content[:700], content[700:]
    spans = [m.span() for m in re.finditer(rb"\d+", head)]
    if not spans:
        return
    chosen = {spans[i % len(spans)]: (v, neg) for i, v, neg in picks}
    out, last = bytearray(), 0
    for (s, e), (v, neg) in sorted(chosen.items()):
        out += head[last:s] + (b"-" if neg else b"") + str(v).encode()
        last = e
    _check(seed, bytes(out + head[last:] + body))


@FUZZ
@given(
    dims=st.tuples(*[st.integers(-2, 2**33)] * 3),
    dtype=st.sampled_from(["uint8", "int16", "float32", "float64", "int128", ""]),
    header=st.integers(-5, 2**40),
    size=st.integers(0, 4096),
)
def test_raw_options(dims, dtype, header, size):
    opts = mspp.ReadOptions(dims=dims, dtype=dtype or None, header_bytes=header)
    _check("x.raw", bytes(size), opts)


# -- issue 12: the fields that describe geometry and values, and the JSON mspp reads ---------

FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, 5e-324, 1e6, 1e-6]),
)


@FUZZ
@given(sp=st.tuples(FLOATS, FLOATS, FLOATS), directions=st.booleans())
def test_nrrd_spacings_and_directions_give_a_drawable_box(sp, directions):
    """Any spacing or space direction a header gives: a Volume whose spacing is finite and
    positive with a box of aspect at most 1e6, and whose voxels are the file's (maybe
    flipped), or one MsppError; never a NumPy warning."""
    from mspp.io._base import MAX_ASPECT

    a = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    if directions:
        rows = [f"({sp[0]!r},0,0)", f"(0,{sp[1]!r},0)", f"(0,0,{sp[2]!r})"]
        field = "space directions: " + " ".join(rows)
        field = f"space: left-posterior-superior\n{field}"
    else:
        field = "spacings: " + " ".join(repr(x) for x in sp)
    head = f"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\n{field}\nencoding: raw\n\n"
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", mspp.MsppWarning)
        path = Path(d) / "s.nrrd"
        path.write_bytes(head.encode() + a.tobytes())
        try:
            v = mspp.load(path)
        except MsppError:
            return
    assert all(math.isfinite(x) and x > 0 for x in v.spacing)
    ext = np.asarray(v.dims) * np.asarray(v.spacing)
    assert ext.max() <= MAX_ASPECT * ext.min() * (1 + 1e-9)
    assert sorted(v.data.ravel().tolist()) == list(range(24))


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | FLOATS | st.text(max_size=8),
    lambda kids: (
        st.lists(kids, max_size=5) | st.dictionaries(st.text(max_size=8), kids, max_size=5)
    ),
    max_leaves=40,
)
TF_KEYS = ["name", "color", "opacity", "data_range", "RGBPoints", "Points", "ColorSpace", "Name"]


@FUZZ
@given(
    doc=st.one_of(
        JSON,
        st.dictionaries(st.sampled_from(TF_KEYS), JSON, max_size=6),
        st.lists(st.dictionaries(st.sampled_from(TF_KEYS), JSON, max_size=6), max_size=3),
    )
)
def test_transfer_function_json_gives_a_function_or_one_error(doc):
    """Any JSON document as --tf FILE.json (mspp's schema or ParaView's): a TransferFunction
    or an InputError."""
    import json

    from mspp import tfio

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "tf.json"
        path.write_text(json.dumps(doc))
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            try:
                tf = tfio.load(path)
            except MsppError:
                return
    assert isinstance(tf, mspp.TransferFunction) and tf.lut().shape == (256, 4)
    assert np.all(np.isfinite(tf.lut()))


@FUZZ
@given(
    values=st.lists(FLOATS, min_size=1, max_size=27),
    dtype=st.sampled_from(["float16", "float32", "float64"]),
)
def test_any_float_values_give_a_report_and_a_window(values, dtype):
    """Whatever floats a volume holds (NaN, Inf, the ends of the type, subnormals): its value
    range, suggested window, histogram and GPU upload, with no NumPy warning."""
    from mspp.gpu.upload import plan_upload
    from mspp.info import describe

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # making float16 from big values
        a = np.resize(np.array(values, dtype=np.float64).astype(dtype), 27).reshape(3, 3, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", mspp.MsppWarning)
        v = Volume(a)
        text = describe(v, "x")
        up = plan_upload(v)
        lo, hi = v.suggested_window()
    assert math.isfinite(lo) and math.isfinite(hi) and lo < hi
    finite = np.isfinite(up.array).all() and 0 < up.texel_scale < math.inf
    assert finite and ("every voxel is NaN or Inf" in text) == (not np.isfinite(a).any())
