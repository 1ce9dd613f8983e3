"""Bad input: one clear InputError from load(), one line and exit 2 from the CLI, no output file;
headers claiming more voxels than the file holds are refused before anything is allocated."""

from __future__ import annotations

import gzip
import tracemalloc
import zlib

import nrrd
import numpy as np
import pytest
from .volume_writers import write_dicom_series, write_vti

import mspp
from mspp.cli import main

NRRD_HEAD = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {sizes}\nencoding: {enc}\n\n"


def _nrrd(tmp_path, sizes="4 4 4", enc="raw", body=b"\0" * 64, name="x.nrrd"):
    p = tmp_path / name
    p.write_bytes(NRRD_HEAD.format(sizes=sizes, enc=enc).encode() + body)
    return p


def _instance(files, number):
    """The file of the slice with InstanceNumber ``number`` (names are shuffled)."""
    import pydicom

    return next(f for f in files if int(pydicom.dcmread(f).InstanceNumber) == number)


def _cases(tmp_path, rng):
    """(path or folder, extra CLI args, message) for every kind of bad input."""
    cases = {}
    cases["missing path"] = (tmp_path / "nope.nrrd", [], "input not found")
    (tmp_path / "notes.xyz").write_text("hello")
    cases["unknown format"] = (tmp_path / "notes.xyz", [], "unknown volume format")
    good = gzip.compress(b"\1" * 64)
    cases["truncated gzip"] = (
        _nrrd(tmp_path, enc="gzip", body=good[: len(good) // 2], name="tg.nrrd"),
        [],
        "truncated",
    )
    cases["corrupt gzip"] = (
        _nrrd(tmp_path, enc="gzip", body=b"\x1f\x8b\x08\x00garbage-garbage", name="cg.nrrd"),
        [],
        "corrupt gzip",
    )
    a = rng.integers(0, 255, (4, 5, 6)).astype(np.uint8)
    write_vti(tmp_path / "z.vti", a, "appended-zlib")
    blob = bytearray((tmp_path / "z.vti").read_bytes())
    i = blob.index(b"_", blob.index(b"<AppendedData")) + 1 + 16  # past the block header
    blob[i + 4 : i + 12] = b"\xff" * 8
    (tmp_path / "zc.vti").write_bytes(bytes(blob))
    cases["corrupt zlib"] = (tmp_path / "zc.vti", [], "corrupt zlib")
    dcm = tmp_path / "dcm"
    paths = write_dicom_series(dcm, a.astype(np.int16), rng=rng)
    paths[2].write_bytes(paths[2].read_bytes()[:-40])  # truncated pixel data
    cases["truncated DICOM"] = (dcm, [], "cannot decode its pixels")
    cases["dims do not match data"] = (_nrrd(tmp_path, "4 4 5", name="m.nrrd"), [], "need 80")
    cases["zero dims"] = (_nrrd(tmp_path, "4 0 4", name="z.nrrd"), [], "positive")
    cases["negative dims"] = (_nrrd(tmp_path, "4 -2 4", name="n.nrrd"), [], "cannot read NRRD")
    cases["dims overflow"] = (
        _nrrd(tmp_path, "4294967296 4294967296 4294967296", name="o.nrrd"),
        [],
        "more than any volume",
    )
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    (empty / "readme.txt").write_text("no volume here")
    cases["directory with no volume"] = (empty, [], "no volume found in directory")
    (tmp_path / "v.raw").write_bytes(b"\0" * 100)
    cases["raw without dims"] = (tmp_path / "v.raw", [], "needs its layout: --dims")
    cases["raw dims vs file size"] = (
        tmp_path / "v.raw",
        ["--dims", "10,10,2", "--dtype", "uint8"],
        "need 200 bytes",
    )
    mixed = tmp_path / "mixed"
    write_dicom_series(mixed, a.astype(np.int16), rng=rng)
    write_dicom_series(mixed, a[:2].astype(np.int16), rng=rng, prefix="other")
    cases["mixed DICOM series"] = (mixed, [], "mixes 2 DICOM series")
    gap = tmp_path / "gap"
    files = write_dicom_series(gap, np.zeros((5, 3, 3), np.int16), rng=rng)
    _instance(files, 3).unlink()  # a slice from the middle
    cases["inconsistent DICOM series"] = (gap, [], "uneven slice spacing")
    return cases


CASE_NAMES = [
    "missing path",
    "unknown format",
    "truncated gzip",
    "corrupt gzip",
    "corrupt zlib",
    "truncated DICOM",
    "dims do not match data",
    "zero dims",
    "negative dims",
    "dims overflow",
    "directory with no volume",
    "raw without dims",
    "raw dims vs file size",
    "mixed DICOM series",
    "inconsistent DICOM series",
]


@pytest.mark.parametrize("case", CASE_NAMES)
@pytest.mark.parametrize("command", ["render", "info"])
def test_bad_input_clear_error_exit_2_no_output(tmp_path, rng, capsys, case, command):
    path, extra, message = _cases(tmp_path, rng)[case]
    out = tmp_path / "out.png"
    argv = [command, str(path), *extra] + (["-o", str(out)] if command == "render" else [])
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mspp: error:"), err
    assert message in lines[0] and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob(".mspp-*"))


def test_gap_and_duplicate_positions_in_dicom(tmp_path, rng):
    gap = tmp_path / "gap"
    files = write_dicom_series(gap, np.zeros((6, 3, 3), np.int16), rng=rng)
    _instance(files, 3).unlink()
    with pytest.raises(mspp.InputError, match="uneven slice spacing"):
        mspp.load(gap)
    import pydicom

    dup = tmp_path / "dup"
    files = write_dicom_series(dup, np.zeros((3, 3, 3), np.int16), rng=rng)
    ds = pydicom.dcmread(files[1])
    ds.ImagePositionPatient = pydicom.dcmread(files[0]).ImagePositionPatient
    ds.save_as(files[1])
    with pytest.raises(mspp.InputError, match="same position"):
        mspp.load(dup)
    odd = tmp_path / "odd"
    files = write_dicom_series(odd, np.zeros((3, 3, 3), np.int16), rng=rng)
    ds = pydicom.dcmread(files[1])
    ds.PixelSpacing = [0.5, 0.5]
    ds.save_as(files[1])
    with pytest.raises(mspp.InputError, match="PixelSpacing"):
        mspp.load(odd)


HUGE = [
    ("huge.nrrd", NRRD_HEAD.format(sizes="10000 10000 10000", enc="raw").encode() + b"\0" * 99),
    (
        "huge.nrrd",
        NRRD_HEAD.format(sizes="10000 10000 10000", enc="gzip").encode()
        + gzip.compress(b"\0" * 99),
    ),
    (
        "huge.vtk",
        b"# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\n"
        b"DIMENSIONS 10000 10000 10000\nSCALARS v float 1\nLOOKUP_TABLE default\n" + b"\0" * 99,
    ),
    ("huge.slc", b"11111\n10000 10000 10000 8\n1 1 1\n2 5 0 1\n0 0 X" + b"\0" * 99),
    (
        "huge.vti",
        b'<VTKFile type="ImageData" compressor="vtkZLibDataCompressor">'
        b'<ImageData WholeExtent="0 9999 0 9999 0 9999"><Piece Extent="0 9999 0 9999 0 9999">'
        b'<PointData><DataArray type="Float32" format="appended" offset="0"/></PointData>'
        b'</Piece></ImageData><AppendedData encoding="raw">_'
        + np.array([1, 2**30, 0, 20], "<u4").tobytes()
        + zlib.compress(b"\0" * 99),
    ),
]


@pytest.mark.parametrize("name,content", HUGE, ids=[f"{n}-{i}" for i, (n, _) in enumerate(HUGE)])
def test_header_claiming_1e12_voxels_refused_before_allocating(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    tracemalloc.start()
    try:
        with pytest.raises(mspp.InputError):
            mspp.load(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20


def test_npy_claiming_more_than_it_holds(tmp_path):
    path = tmp_path / "big.npy"
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": "<f4", "fortran_order": False, "shape": (10000, 10000, 10000)}
        )
        f.write(b"\0" * 64)
    with pytest.raises(mspp.InputError, match="cannot read NumPy"):
        mspp.load(path)


def test_truncated_raw_nrrd_detached(tmp_path, rng):
    a = rng.integers(0, 255, (4, 4, 4)).astype(np.uint8)
    nrrd.write(str(tmp_path / "d.nhdr"), a, {"encoding": "raw"}, detached_header=True)
    data = next(p for p in tmp_path.iterdir() if p.suffix == ".raw")
    data.write_bytes(data.read_bytes()[:50])
    with pytest.raises(mspp.InputError, match="need 64 bytes"):
        mspp.load(tmp_path / "d.nhdr")
