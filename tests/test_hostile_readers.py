"""Hostile input for the readers other than NRRD (issue 12): decompression bombs decoded into
the memory budget (downsampled while they are read, or refused in one line), declared sizes
checked before anything is allocated, truncated and inconsistent files, and spacings that
cannot be used repaired with one warning. Memory is measured in a child process (its peak
resident set), so memory-mapped pages and the parsers' own buffers count too."""

from __future__ import annotations

import gzip
import os
import subprocess
import sys

import numpy as np
import pytest

import mspp
from mspp.errors import MsppWarning

from .test_hostile import _mspp, _one_error
from .volume_writers import (
    dicom_rle_series,
    nifti_gz_bomb,
    npz_bomb,
    slc_bomb,
    tiff_bomb,
    vti_bomb,
    write_dicom_series,
    write_legacy_vtk,
    write_slc,
    write_vti,
)

MIB = 2**20

pytestmark = pytest.mark.skipif(
    not os.path.exists("/proc/self/status"), reason="peak memory is read from /proc"
)


def _one_warning(capsys, *argv) -> str:
    code, lines, _ = _mspp(capsys, *argv)
    assert code == 0 and len(lines) == 1 and lines[0].startswith("mspp: warning:"), lines
    return lines[0]


_CHILD = """
import sys
sys.argv[0] = "mspp"
out = sys.argv.pop(1)
if sys.argv[1] == "load":
    import mspp
    from mspp.resample import machine_budget
    v = mspp.load(sys.argv[2], max_bytes=machine_budget())
    print(" x ".join(map(str, v.dims)))
    rc = 0
else:
    from mspp.cli import main
    rc = main(sys.argv[1:])
# VmHWM, this image's peak: ru_maxrss would keep the parent's from before exec
hwm = next(x for x in open("/proc/self/status") if x.startswith("VmHWM:")).split()[1]
open(out, "w").write(str(int(hwm) * 1024))
sys.exit(rc)
"""


def _child(tmp_path, *argv) -> tuple[subprocess.CompletedProcess, int]:
    """``mspp ARGV`` (or ``load PATH``: :func:`mspp.load` with the machine's budget) in a
    child process: the run and its peak resident set in bytes (``VmHWM``; memory-mapped
    pages count)."""
    peak = tmp_path / "peak.txt"
    run = subprocess.run(
        [sys.executable, "-c", _CHILD, str(peak), *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert "Traceback" not in run.stderr, run.stderr
    return run, int(peak.read_text()) if peak.exists() else 0


@pytest.fixture(scope="module")
def baseline(tmp_path_factory) -> int:
    """The peak resident set of ``mspp info`` on a tiny file with every reader's library
    imported: what any child takes before it holds a volume."""
    d = tmp_path_factory.mktemp("baseline")
    np.save(d / "tiny.npy", np.zeros((2, 2, 2), np.uint8))
    imports = "import nibabel, pydicom, tifffile, pydicom.pixels; "
    run = subprocess.run(
        [sys.executable, "-c", imports + _CHILD, str(d / "peak.txt"), "info", str(d / "tiny.npy")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    return int((d / "peak.txt").read_text())


# -- the shared streaming decoder ------------------------------------------------------------


def test_gzip_members_ending_on_a_decode_chunk_are_read_once(tmp_path):
    """Two gzip members of twice the decoder's 2 MiB output chunk each: zlib then gives the
    bytes after the first member both as unused data and as unconsumed input; reading both
    repeated the second member (and, over many members, grew without bound)."""
    a = np.arange(512 * 128 * 128, dtype=np.uint32).astype(np.uint8).reshape(512, 128, 128)
    head = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 128 128 512\nencoding: gzip\n\n"
    raw = a.tobytes()
    half = len(raw) // 2
    p = tmp_path / "m.nrrd"
    p.write_bytes(head + gzip.compress(raw[:half]) + gzip.compress(raw[half:]))
    assert np.array_equal(mspp.load(p).data, a)


# -- decompression bombs: decoded into the budget -------------------------------------------

N = 512
"""Bombs decode to 512^3 uint8 = 128 MiB (the TIFF stack to 128 pages of 1024 x 1024, the
DICOM series to 32 slices of 1024 x 1024 int16, 64 MiB)."""

BOMBS = {
    "nii.gz": lambda d: nifti_gz_bomb(d / "b.nii.gz", N) or d / "b.nii.gz",
    "tif": lambda d: tiff_bomb(d / "b.tif", 1024, 128) or d / "b.tif",
    "vti": lambda d: vti_bomb(d / "b.vti", N) or d / "b.vti",
    "npz": lambda d: npz_bomb(d / "b.npz", N) or d / "b.npz",
    "slc": lambda d: slc_bomb(d / "b.slc", N) or d / "b.slc",
    "dicom": lambda d: dicom_rle_series(d / "dcm", 32, 1024) and d / "dcm",
    "vtk": lambda d: (
        write_legacy_vtk(d / "b.vtk", np.zeros((N, N, N), np.uint8), True) or d / "b.vtk"
    ),
    "npy": lambda d: np.save(d / "b.npy", np.zeros((N, N, N), np.uint8)) or d / "b.npy",
}


@pytest.mark.parametrize("kind", list(BOMBS))
def test_a_bomb_is_read_within_the_memory_budget(tmp_path, baseline, kind):
    """``mspp info --max-memory 8`` on a small file that decodes to 64 or 128 MiB: downsampled
    while it is read, announced in one line, and the process never holds much more than the
    8 MiB result. The old readers decoded the whole volume first (the
    NIfTI, VTI and DICOM readers several copies of it), then downsampled."""
    path = BOMBS[kind](tmp_path)
    run, peak = _child(tmp_path, "info", path, "--max-memory", 8)
    assert run.returncode == 0, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "downsampled by" in lines[0] and "8 MiB" in lines[0], lines
    assert peak - baseline < 8 * MIB + 24 * MIB, f"{(peak - baseline) / MIB:.0f} MiB"


@pytest.mark.parametrize("kind", ["nii.gz", "vti", "dicom"])
def test_a_volume_within_the_budget_is_held_once(tmp_path, baseline, kind):
    """Without a budget the whole volume, decoded once: at most 1.2 times its size (the old
    NIfTI and VTI readers held two copies, the DICOM reader four and more)."""
    path = BOMBS[kind](tmp_path)
    run, peak = _child(tmp_path, "load", path)
    assert run.returncode == 0, run.stderr
    size = 64 * MIB if kind == "dicom" else N**3
    assert peak - baseline < 1.2 * size, f"{(peak - baseline) / MIB:.0f} MiB for {size / MIB:.0f}"


# -- a part that can only be decoded whole, beyond the budget: one line ----------------------


def test_a_dicom_slice_beyond_the_budget_is_refused_before_decoding(tmp_path, capsys):
    """One RLE slice of 4096 x 4096 int16 (32 MiB from 16 KB) under --max-memory 16: refused,
    saying what it needs and which option gives it (the old reader decoded it, then shrank)."""
    dicom_rle_series(tmp_path / "d", 2, 4096)
    out = tmp_path / "o.png"
    line = _one_error(capsys, "render", tmp_path / "d", "-o", out, "--max-memory", 16)
    assert "one slice of 4096 x 4096 needs 32 MiB" in line and "--max-memory 32" in line
    assert not out.exists()
    code, lines, _ = _mspp(capsys, "info", tmp_path / "d", "--max-memory", 64)
    assert code == 0 and lines == []


def test_a_dicom_slice_its_file_cannot_hold_is_refused(tmp_path, capsys):
    """Rows and Columns of 65535 over 8 bytes of pixels: one line, before pydicom is asked."""
    (p,) = write_dicom_series(tmp_path / "d", np.zeros((1, 2, 2), np.int16))
    import pydicom

    ds = pydicom.dcmread(p)
    ds.Rows = ds.Columns = 65535
    ds.save_as(p)
    line = _one_error(capsys, "info", p)
    assert "declares 65535 x 65535 pixels" in line


def test_a_tiff_page_beyond_the_budget_is_refused(tmp_path, capsys):
    tiff_bomb(tmp_path / "p.tif", 2048, 1)  # one 4 MiB page from 4 KB
    line = _one_error(capsys, "info", tmp_path / "p.tif", "--max-memory", 2)
    assert "a page of 2048 x 2048 uint8 needs 4 MiB" in line and "--max-memory 4" in line


# -- values the type cannot hold: refused, not wrapped ----------------------------------------


@pytest.mark.parametrize("kind", ["vti", "vtk", "nrrd"])
def test_ascii_values_out_of_the_type_are_refused(tmp_path, capsys, kind):
    """300 in unsigned 8-bit ASCII data used to wrap to 44 quietly."""
    a = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    p = tmp_path / f"a.{kind}"
    if kind == "nrrd":
        head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: ascii\n\n"
        p.write_text(head + " ".join(map(str, a.ravel().tolist()[:-1])) + " 300\n")
    elif kind == "vti":
        write_vti(p, a, "ascii")
        p.write_bytes(p.read_bytes().replace(b" 23<", b" 300<").replace(b" 23\n", b" 300\n"))
    else:
        write_legacy_vtk(p, a, binary=False)
        p.write_bytes(p.read_bytes().replace(b" 23\n", b" 300\n"))
    assert "the value 300 does not fit the data type uint8" in _one_error(capsys, "info", p)


# -- spacings that cannot be used: repaired, keeping the valid axes, and said ----------------


def _nifti_pixdim(path, a, pixdim):
    import nibabel as nib

    h = nib.Nifti1Header()
    h.set_data_dtype(a.dtype)
    h.set_data_shape(a.shape[::-1])
    h["pixdim"][1:4] = pixdim
    h["vox_offset"] = 352
    path.write_bytes(h.binaryblock + bytes(4) + a.tobytes())


def _dicom_spacing(path, a, ps):
    import pydicom

    files = write_dicom_series(path, a.astype(np.int16), intercept=0)
    for f in files:
        ds = pydicom.dcmread(f)
        ds.PixelSpacing = ps
        ds.save_as(f)
    return path


SPACING_CASES = {
    # kind: (write(path, a) -> file, spacing, [z][y][x] as read from a, why)
    "vti nan": (
        lambda p, a: write_vti(p / "s.vti", a, "appended-raw", spacing=("nan", 2, 0)),
        (2, 2, 2),
        lambda a: a,
        "x nan is not a spacing; z 0 is not a spacing",
    ),
    "vti negative": (
        lambda p, a: write_vti(p / "s.vti", a, "appended-zlib", spacing=(1, -2, 3)),
        (1, 2, 3),
        lambda a: a[:, ::-1, :],
        "negative in the file (1, -2, 3): y flipped",
    ),
    "vtk negative": (
        lambda p, a: write_legacy_vtk(p / "s.vtk", a, True, spacing=(-1, 2, 3)),
        (1, 2, 3),
        lambda a: a[:, :, ::-1],
        "negative in the file (-1, 2, 3): x flipped",
    ),
    "vtk zero": (
        lambda p, a: write_legacy_vtk(p / "s.vtk", a, False, spacing=(0, 2, 3)),
        (2, 2, 3),
        lambda a: a,
        "x 0 is not a spacing",
    ),
    "slc nan": (
        lambda p, a: write_slc(p / "s.slc", a, True, spacing=(1, float("nan"), 3)),
        (1, 1, 3),
        lambda a: a,
        "y nan is not a spacing",
    ),
    "nifti nan": (
        lambda p, a: _nifti_pixdim(p / "s.nii", a, [2, np.nan, 3]),
        (2, 2, 3),
        lambda a: a,  # no usable affine: as stored
        "y nan is not a spacing",
    ),
    "dicom zero": (
        lambda p, a: _dicom_spacing(p / "d", a, [0, 2]),  # rows (y), columns (x)
        (2, 1, 1),
        lambda a: a,
        "y 0 is not a spacing",
    ),
}


@pytest.mark.parametrize("kind", list(SPACING_CASES))
def test_unusable_spacings_are_repaired_and_said(tmp_path, capsys, kind):
    """The old readers refused (DICOM), or took 1 for every axis or for the bad one without a
    word, or dropped the sign of a negative spacing."""
    write, spacing, view, why = SPACING_CASES[kind]
    a = np.arange(4 * 5 * 6, dtype=np.uint8).reshape(4, 5, 6)
    write(tmp_path, a)
    (path,) = [p for p in tmp_path.iterdir()]
    with pytest.warns(MsppWarning) as record:
        v = mspp.load(path)
    messages = [str(r.message) for r in record if issubclass(r.category, MsppWarning)]
    assert any(why in m for m in messages), messages
    assert v.spacing == pytest.approx(spacing) and np.array_equal(v.data, view(a))
    code, lines, out = _mspp(capsys, "info", path)
    assert code == 0 and lines and all(x.startswith("mspp: warning:") for x in lines), lines
    assert why in out


def test_nibabels_header_repairs_are_one_warning_each(tmp_path, capsys):
    """nibabel fixes a zero pixdim itself and logs it on stderr in its own words; mspp says
    it as a warning line instead."""
    a = np.arange(24, dtype=np.int16).reshape(2, 3, 4)
    _nifti_pixdim(tmp_path / "z.nii", a, [0, 1, 1])
    line = _one_warning(capsys, "info", tmp_path / "z.nii")
    assert "header repaired: pixdim[1,2,3] should be non-zero" in line


# -- NIfTI: 4-D files, rescaling, streaming equals whole decoding -----------------------------


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
def test_nifti_first_volume_rescaled_and_shrunk_while_read(tmp_path, rng, suffix):
    import nibabel as nib

    from mspp.resample import downsample

    a = rng.integers(0, 1000, (7, 6, 5, 3)).astype(np.int16)  # x, y, z, t
    img = nib.Nifti1Image(a, np.diag([-1.0, -1.0, 1.0, 1.0]))
    img.header.set_slope_inter(0.5, -10)
    nib.save(img, tmp_path / f"s{suffix}")
    v = mspp.load(tmp_path / f"s{suffix}")
    ref = a[..., 0].transpose(2, 1, 0) * 0.5 - 10
    assert v.data.dtype == np.float32 and np.array_equal(v.data, ref)
    assert v.meta["volumes"] == "first of 3" and "slope 0.5" in v.meta["rescale"]
    with pytest.warns(MsppWarning, match="downsampled by 3"):
        s = mspp.load(tmp_path / f"s{suffix}", max_size=3)
    assert np.array_equal(s.data, downsample(v, (3, 3, 3)).data)
