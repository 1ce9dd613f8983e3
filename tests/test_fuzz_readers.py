"""Fuzzing the readers (hypothesis): random bytes behind each format's magic, and real headers
with bytes flipped, numbers replaced by extreme ones, or the file cut short. Only mspp's own
error type may escape, and no input may make a reader allocate more than a few times what the
file could hold (traced with tracemalloc, which sees NumPy's buffers). The header fields of
NIfTI, VTI, DICOM and TIFF files are fuzzed one by one too, read under a 1 MiB memory budget
that no declared size may make a reader exceed."""

from __future__ import annotations

import base64
import gzip
import math
import os
import re
import tempfile
import tracemalloc
import warnings
import zlib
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


# -- issue 12, second pass: the header fields of NIfTI, VTI, DICOM and TIFF, under a budget ----
#
# A small valid file of zeros is built from its fields, up to four of which are replaced by
# valid, extreme or nonsense values; zeros compress well, so a header may declare up to ~1100
# times the file. Read with a 1 MiB memory budget, a reader gives a Volume that fits the budget
# or one MsppError, and never holds much more than the budget, whatever the header declares.

BUDGET = 2**20
HEADERS = settings(FUZZ, max_examples=int(os.environ.get("MSPP_FUZZ_EXAMPLES", "60")))
SIZES = st.sampled_from([0, 1, 2, 3, 5, 64, 255, 1000, 4096, 32767, -1, 2**31 - 1])
NUMBERS = st.one_of(FLOATS, st.sampled_from([1.0, 2.0, 0.5]))


def _fields(data, base: dict, choices: dict) -> dict:
    """``base`` with up to four of its fields drawn from ``choices``."""
    names = data.draw(st.lists(st.sampled_from(sorted(choices)), max_size=4, unique=True))
    return {**base, **{n: data.draw(choices[n], label=n) for n in names}}


def _check_budget(path: Path) -> None:
    """Load ``path`` with a 1 MiB budget: a Volume within it, or one MsppError."""
    from mspp.resample import texture_bytes_per_voxel

    tracemalloc.start()
    try:
        v = mspp.load(path, max_bytes=BUDGET)
    except MsppError:
        v = None
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    if v is not None:
        assert v.data.size * texture_bytes_per_voxel(v.data.dtype) <= BUDGET
        assert all(math.isfinite(s) and s > 0 for s in v.spacing)
    size = sum(f.stat().st_size for f in path.iterdir()) if path.is_dir() else path.stat().st_size
    assert peak < 12 * BUDGET + 16 * size, f"{peak / 2**20:.1f} MiB from {size} bytes"


INT16 = st.sampled_from([0, 1, 2, 3, 5, 64, 255, 1000, 4096, 32767, -1, -32768])
NIFTI = {
    "ndim": st.sampled_from([3, 4, 2, 0, 8, -1]),
    "dims": st.tuples(INT16, INT16, INT16),
    "t": st.sampled_from([1, 2, 0, -1, 1000]),
    "code": st.sampled_from([2, 4, 8, 16, 64, 256, 512, 768, 128, 32, 1, 0, 999]),
    "offset": st.sampled_from([352.0, 0.0, 348.0, 353.0, 1e10, -5.0, math.nan]),
    "pixdim": st.tuples(NUMBERS, NUMBERS, NUMBERS),
    "scale": st.tuples(NUMBERS, NUMBERS),
    "sform": st.tuples(*[NUMBERS] * 4),
    "body": st.integers(0, 1 << 18),
    "gz": st.booleans(),
}
BITS = {2: 8, 4: 16, 8: 32, 16: 32, 64: 64, 256: 8, 512: 16, 768: 32}


@HEADERS
@given(data=st.data())
def test_nifti_header_fields(data):
    base = {"ndim": 3, "dims": (40, 30, 20), "t": 1, "code": 2, "offset": 352.0}
    base |= {"pixdim": (1.0, 1.0, 1.0), "scale": (1.0, 0.0), "body": 24000, "gz": True}
    v = _fields(data, base, NIFTI)
    h = nib.Nifti1Header()
    h["dim"] = [v["ndim"], *v["dims"], v["t"], 1, 1, 1]
    h["datatype"], h["bitpix"] = v["code"], BITS.get(v["code"], 8)
    h["vox_offset"], h["scl_slope"], h["scl_inter"] = v["offset"], *v["scale"]
    h["pixdim"][1:4] = v["pixdim"]
    if "sform" in v:
        x, y, z, w = v["sform"]
        h["sform_code"], h["srow_x"], h["srow_y"], h["srow_z"] = (
            1,
            [x, 0, 0, 0],
            [0, y, 0, 0],
            [0, 0, z, w],
        )
    raw = h.binaryblock + bytes(4) + bytes(v["body"])
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / ("x.nii.gz" if v["gz"] else "x.nii")
        path.write_bytes(gzip.compress(raw, 6) if v["gz"] else raw)
        _check_budget(path)


VTI = {
    "extent": st.tuples(*[st.sampled_from([0, 1, 3, 63, 1023, 4095, -1, 2**31 - 1])] * 3),
    "whole": st.tuples(*[st.sampled_from([0, 1, 3, 63, 1023, 4095, -1])] * 3),
    "type": st.sampled_from(["UInt8", "Int16", "Float32", "Float64", "UInt64", "Bad"]),
    "header": st.sampled_from(["UInt32", "UInt64", "Int8"]),
    "layout": st.sampled_from(["appended", "binary", "ascii", "raw", "base64"]),
    "nblocks": st.sampled_from([1, 2, 0, 3, 2**31, 2**32 - 1]),
    "block": st.sampled_from([1 << 16, 1 << 20, 1 << 30, 0, 7]),
    "last": st.sampled_from([0, 1, 1 << 16, 1 << 30]),
    "body": st.integers(0, 1 << 20),
    "spacing": st.tuples(NUMBERS, NUMBERS, NUMBERS),
    "direction": st.tuples(*[NUMBERS] * 9),
}


@HEADERS
@given(data=st.data())
def test_vti_header_fields(data):
    base = {"extent": (63, 63, 63), "type": "UInt8", "header": "UInt32", "layout": "appended"}
    base |= {"nblocks": 1, "block": 1 << 18, "last": 0, "body": 1 << 18}
    v = _fields(data, base, VTI)
    ext = " ".join(f"0 {e}" for e in v["extent"])
    whole = " ".join(f"0 {e}" for e in v.get("whole", v["extent"]))
    hdt, layout = ("<u8" if v["header"] == "UInt64" else "<u4"), v["layout"]
    comp = zlib.compress(bytes(v["body"]), 6)
    count = min(v["nblocks"], 4)
    head = np.array([v["nblocks"], v["block"], v["last"], *[len(comp)] * count], "<u8")
    blob = head.astype(hdt).tobytes() + comp * max(count, 1)
    if layout in ("raw", "base64"):  # uncompressed, appended
        blob = np.array([v["body"]], hdt).tobytes() + bytes(v["body"])
    compressor = ' compressor="vtkZLibDataCompressor"' if layout in ("appended", "binary") else ""
    fmt = "appended" if layout in ("appended", "raw", "base64") else layout
    text = {"binary": base64.b64encode(blob), "ascii": b"0 " * min(v["body"], 1 << 16)}
    extra = f' Spacing="{" ".join(map(repr, v.get("spacing", (1, 1, 1))))}"'
    if "direction" in v:
        extra += f' Direction="{" ".join(map(repr, v["direction"]))}"'
    xml = (
        (
            f'<?xml version="1.0"?><VTKFile type="ImageData" header_type="{v["header"]}"'
            f'{compressor}><ImageData WholeExtent="{whole}"{extra}><Piece Extent="{ext}">'
            f'<PointData><DataArray type="{v["type"]}" Name="v" format="{fmt}" offset="0">'
        ).encode()
        + text.get(layout, b"")
        + b"</DataArray></PointData></Piece></ImageData>"
    )
    if fmt == "appended":
        enc = "base64" if layout == "base64" else "raw"
        body = base64.b64encode(blob) if layout == "base64" else blob
        xml += f'<AppendedData encoding="{enc}">_'.encode() + body + b"</AppendedData>"
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "x.vti").write_bytes(xml + b"</VTKFile>")
        _check_budget(Path(d) / "x.vti")


DICOM = {
    "rows": st.sampled_from([1, 4, 255, 4096, 65535, 0]),
    "cols": st.sampled_from([1, 4, 255, 4096, 65535, 0]),
    "bits": st.sampled_from([8, 16, 32, 12, 1, 64]),
    "signed": st.sampled_from([0, 1, 2]),
    "samples": st.sampled_from([1, 3, 0]),
    "frames": st.sampled_from([0, 1, 2, 2**31 - 1]),
    "spacing": st.tuples(NUMBERS, NUMBERS),
    "rescale": st.tuples(NUMBERS, NUMBERS),
    "pixels": st.integers(0, 1 << 16),
    "rle": st.booleans(),
    "slices": st.integers(1, 3),
}


@HEADERS
@given(data=st.data())
def test_dicom_header_fields(data):
    import pydicom
    from hypothesis import assume
    from pydicom.encaps import encapsulate
    from pydicom.uid import RLELossless

    base = {"rows": 128, "cols": 128, "bits": 16, "signed": 1, "samples": 1}
    base |= {"spacing": (1.0, 1.0), "rescale": (1.0, -1024.0), "rle": True, "slices": 2}
    v = _fields(data, base, DICOM)
    rows, cols, bits = v["rows"], v["cols"], v["bits"]
    with tempfile.TemporaryDirectory() as d:
        files = write_dicom_series(Path(d) / "s", np.zeros((v["slices"], 1, 1), np.int16))
        for p in files:
            ds = pydicom.dcmread(p)
            ds.Rows, ds.Columns, ds.BitsAllocated, ds.BitsStored = rows, cols, bits, bits
            ds.HighBit = max(bits - 1, 0)
            ds.PixelRepresentation, ds.SamplesPerPixel = v["signed"], v["samples"]
            if "frames" in v:
                ds.NumberOfFrames = v["frames"]
            ds.PixelSpacing = [f"{x:.6g}"[:16] for x in v["spacing"]]
            ds.RescaleSlope, ds.RescaleIntercept = (f"{x:.6g}"[:16] for x in v["rescale"])
            n = v.get("pixels", rows * cols * max(bits // 8, 1))
            if v["rle"]:  # runs of 128 zeros: ~64 times smaller than the pixels
                segs = max(bits // 8, 1)
                seg = b"\x81\x00" * (n // segs // 128)
                offsets = [64 + k * len(seg) for k in range(segs)]
                head = np.array([segs, *offsets, *[0] * (15 - segs)], "<u4").tobytes()
                ds.file_meta.TransferSyntaxUID = RLELossless
                ds.PixelData = encapsulate([head + seg * segs])
                ds["PixelData"].VR = "OB"
                ds["PixelData"].is_undefined_length = True
            else:
                ds.PixelData = bytes(n)
            try:
                ds.save_as(p, enforce_file_format=True)
            except Exception:  # pydicom refuses to write some of these values
                assume(False)
        _check_budget(files[0].parent)


def _tiff(tags: dict[int, int], data: bytes, pages: int) -> bytes:
    """A little-endian TIFF of ``pages`` IFDs, each with ``tags`` (LONG values; StripOffsets
    pointing at ``data``, which every page shares)."""
    import struct

    ifd = 2 + 12 * len(tags) + 4
    start = 8 + pages * ifd
    out = bytearray(b"II*\x00" + struct.pack("<I", 8))
    for k in range(pages):
        out += struct.pack("<H", len(tags))
        for tag, value in sorted({**tags, 273: start}.items()):
            out += struct.pack("<HHII", tag, 4, 1, value & 0xFFFFFFFF)
        out += struct.pack("<I", 8 + (k + 1) * ifd if k < pages - 1 else 0)
    return bytes(out) + data


TIFF = {
    "width": st.sampled_from([1, 4, 255, 4096, 65535, 0]),
    "height": st.sampled_from([1, 4, 255, 4096, 65535, 0]),
    "bits": st.sampled_from([8, 16, 32, 64, 1, 12]),
    "format": st.sampled_from([1, 2, 3, 7]),
    "compression": st.sampled_from([1, 8, 32946, 5, 32773, 7, 50000]),
    "rows_per_strip": st.sampled_from([1, 4, 2**32 - 1, 0]),
    "counts": st.sampled_from([1, 64, 2**20, 2**31, 0]),
    "pages": st.integers(1, 6),
    "body": st.integers(0, 1 << 20),
}


@HEADERS
@given(data=st.data())
def test_tiff_tags(data):
    base = {"width": 512, "height": 512, "bits": 8, "format": 1, "compression": 8}
    base |= {"rows_per_strip": 512, "pages": 4, "body": 512 * 512}
    v = _fields(data, base, TIFF)
    body = bytes(v["body"])
    strip = zlib.compress(body) if v["compression"] in (8, 32946) else body
    tags = {256: v["width"], 257: v["height"], 258: v["bits"], 259: v["compression"], 262: 1}
    tags |= {277: 1, 278: v["rows_per_strip"], 279: v.get("counts", len(strip)), 339: v["format"]}
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "x.tif").write_bytes(_tiff(tags, strip, v["pages"]))
        _check_budget(Path(d) / "x.tif")


ZARR = {
    "shape": st.sampled_from(
        [
            [40, 30, 20],
            [0, 4, 4],
            [1, 1, 1],
            [4096, 4096, 4096],
            [-1, 4, 4],
            [4, 4],
            [1, 1, 4, 4, 4],
        ]
    ),
    "chunks": st.sampled_from([[16, 16, 16], [0, 4, 4], [1, 1, 1], [2**31 - 1] * 3, [4, 4]]),
    "dtype": st.sampled_from(["|u1", "<u2", "<f4", "<f8", "|b1", "<c8", "|S3", "<M8[s]", "x"]),
    "fill_value": st.sampled_from([0, None, "NaN", "Infinity", 1e308, "x", 300]),
    "compressor": st.sampled_from([None, {"id": "zlib", "level": 1}, {"id": "nope"}]),
    "order": st.sampled_from(["C", "F", "X"]),
    "chunk_bytes": st.sampled_from([0, 1, 16 * 16 * 16, 1 << 18]),
    "multiscales": st.sampled_from(
        [None, [], [{}], [{"axes": ["z"], "datasets": [{"path": "9"}]}]]
    ),
}


@HEADERS
@given(data=st.data())
def test_zarr_metadata_fields(data):
    """A zarr v2 store's ``.zarray`` (and an OME ``multiscales`` in ``.zattrs``) with fields
    drawn from valid, extreme and nonsense values: a Volume within the budget or one
    MsppError, memory bounded, whatever the metadata declares."""
    import json

    pytest.importorskip("zarr")
    base = {"shape": [40, 30, 20], "chunks": [16, 16, 16], "dtype": "|u1", "fill_value": 0}
    base |= {"compressor": {"id": "zlib", "level": 1}, "order": "C", "chunk_bytes": 4096}
    base |= {"multiscales": None}
    v = _fields(data, base, ZARR)
    meta = {k: v[k] for k in ("shape", "chunks", "dtype", "fill_value", "compressor", "order")}
    meta |= {"zarr_format": 2, "filters": None}
    body = bytes(v["chunk_bytes"])
    if v["compressor"] and v["compressor"].get("id") == "zlib":
        body = zlib.compress(body)
    with tempfile.TemporaryDirectory() as d:
        store = Path(d) / "x.zarr"
        store.mkdir()
        (store / ".zarray").write_text(json.dumps(meta))
        if v["multiscales"] is not None:
            (store / ".zattrs").write_text(json.dumps({"multiscales": v["multiscales"]}))
        for name in ("0.0.0", "1.0.0", "0.1.0", "2.1.1"):
            (store / name).write_bytes(body)
        _check_budget(store)


def test_zarr_with_too_many_chunks_is_refused_at_once(tmp_path):
    """Counting 4096^3 chunks of one voxel took minutes (zarr lists what it would read): more
    than MAX_CHUNKS is one error, before any is counted."""
    import json

    pytest.importorskip("zarr")
    from mspp.io.zarrstore import MAX_CHUNKS

    store = tmp_path / "x.zarr"
    store.mkdir()
    meta = {"shape": [4096] * 3, "chunks": [1] * 3, "dtype": "|u1", "fill_value": 0}
    meta |= {"compressor": None, "order": "C", "zarr_format": 2, "filters": None}
    (store / ".zarray").write_text(json.dumps(meta))
    with pytest.raises(MsppError, match=f"at most {MAX_CHUNKS}"):
        mspp.load(store)
