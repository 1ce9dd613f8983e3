"""Every reader against known arrays: the published originals bit for bit against their NRRDs
(DATASETS.md), and files the tests write in each format and variant."""

from __future__ import annotations

import hashlib
import json

import nibabel as nib
import nrrd
import numpy as np
import pytest
import tifffile
from .volume_writers import (
    write_dicom_series,
    write_legacy_vtk,
    write_slc,
    write_vti,
)

import mspp
from mspp.io import FORMATS, READERS, detect
from mspp.io._orient import to_world_axes


def sha16(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(a.astype(a.dtype.newbyteorder("<")).tobytes()).hexdigest()[:16]


# DATASETS.md: originals/ and the NRRD of the same name, with the listed sha256 prefix.
ORIGINALS = [
    ("aneurism.vti", "aneurism.nrrd", "vti", "2826a66db406f19b"),
    ("hydrogen.vti", "hydrogen_orbital.nrrd", "vti", "789756a94c4e8b43"),
    ("ironProt.vtk", "ironprot.nrrd", "vtk", "e55377a16495bebf"),
    ("nut.slc", "nut.nrrd", "slc", "26996431ccf4e915"),
    ("tooth.nrrd", "tooth.nrrd", "nrrd", "1ae7d4681ad9b58c"),
]


@pytest.mark.parametrize("original,nrrd_name,fmt,digest", ORIGINALS, ids=[o[0] for o in ORIGINALS])
def test_originals_decode_bit_for_bit(datasets, original, nrrd_name, fmt, digest):
    a = mspp.load(datasets / "originals" / original)
    b = mspp.load(datasets / nrrd_name)
    assert a.meta["format"] == fmt
    assert sha16(a.data) == sha16(b.data) == digest
    assert a.data.dtype == b.data.dtype and a.data.shape == b.data.shape
    assert a.spacing == pytest.approx(b.spacing)


@pytest.mark.parametrize(
    "name,sha",
    [
        ("engine.nrrd", "15cf29cdde69cd6c"),
        ("stent_ct.nrrd", "8431cfdc59600c1a"),
        ("headsq_quarter.nrrd", "74011a3339b1a56c"),
    ],
)
def test_shared_nrrds_checksums(datasets, name, sha):
    assert sha16(mspp.load(datasets / name).data) == sha


def test_every_format_is_registered_once():
    names = {"nrrd", "nifti", "dicom", "tiff", "raw", "numpy", "vti", "vtk", "slc", "zarr"}
    assert set(FORMATS) == names
    for ext in (".nrrd", ".nhdr", ".nii", ".nii.gz", ".dcm", ".tif", ".raw", ".npy", ".vti"):
        assert ext in READERS


# -- NRRD --------------------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", ["raw", "gzip", "bzip2", "ascii"])
@pytest.mark.parametrize("dtype", ["uint8", "int8", "int16", "uint32", "float32", "float64"])
def test_nrrd_encodings_and_dtypes(tmp_path, rng, encoding, dtype):
    a = (rng.random((4, 5, 6)) * 100).astype(dtype)
    path = tmp_path / "v.nrrd"
    nrrd.write(str(path), a, {"encoding": encoding}, index_order="C")
    v = mspp.load(path)
    assert v.data.dtype == a.dtype and np.array_equal(v.data, a)


def test_nrrd_big_endian_and_detached_gzip(tmp_path, rng):
    a = rng.integers(-3000, 3000, (3, 4, 5)).astype(np.int16)
    path = tmp_path / "v.nhdr"
    nrrd.write(
        str(path), a, {"endian": "big", "encoding": "gzip"}, index_order="C", detached_header=True
    )
    assert any(p.suffix == ".gz" for p in tmp_path.iterdir())  # the data file beside it
    v = mspp.load(path)
    assert np.array_equal(v.data, a) and v.data.dtype == np.int16


def test_nrrd_ras_space_directions_turned_to_lps(tmp_path, rng):
    a = rng.integers(0, 255, (3, 4, 5)).astype(np.uint8)
    header = {
        "space": "right-anterior-superior",
        "space directions": [[2.0, 0, 0], [0, 3.0, 0], [0, 0, 4.0]],
    }
    nrrd.write(str(tmp_path / "r.nrrd"), a, header, index_order="C")
    v = mspp.load(tmp_path / "r.nrrd")
    assert np.array_equal(v.data, a[:, ::-1, ::-1])  # +x was R: now L; +y was A: now P
    assert v.spacing == (2.0, 3.0, 4.0)


# -- NIfTI -------------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
def test_nifti_orientation_and_voxel_size(tmp_path, headsq, suffix):
    a = np.asarray(headsq.data)
    xyz = a.transpose(2, 1, 0)  # nibabel indexes [i][j][k]
    sx, sy, sz = headsq.spacing
    # voxel axes already L, P, S (RAS affine with negative x and y): nothing to turn
    lps = nib.Nifti1Image(xyz, np.diag([-sx, -sy, sz, 1.0]))
    nib.save(lps, tmp_path / f"lps{suffix}")
    v = mspp.load(tmp_path / f"lps{suffix}")
    assert v.meta["format"] == "nifti" and v.meta["orientation"].startswith("LPS")
    assert sha16(v.data) == "74011a3339b1a56c" and v.spacing == pytest.approx(headsq.spacing)
    # the same voxels stored R, A, S: read back flipped onto L, P
    ras = nib.Nifti1Image(xyz, np.diag([sx, sy, sz, 1.0]))
    nib.save(ras, tmp_path / f"ras{suffix}")
    w = mspp.load(tmp_path / f"ras{suffix}")
    assert np.array_equal(w.data, a[:, ::-1, ::-1])


def test_nifti_scaling_applied(tmp_path, rng):
    a = rng.integers(0, 1000, (5, 4, 3)).astype(np.int16)
    img = nib.Nifti1Image(a, np.diag([-1.0, -1.0, 1.0, 1.0]))
    img.header.set_slope_inter(0.5, -10)
    nib.save(img, tmp_path / "s.nii")
    v = mspp.load(tmp_path / "s.nii")
    assert np.allclose(v.data, a.transpose(2, 1, 0) * 0.5 - 10)
    assert "rescale" in v.meta


# -- DICOM -------------------------------------------------------------------------------------


def test_dicom_series_sorted_rescaled_spaced(dicom_series, headsq):
    v = mspp.load(dicom_series)
    assert v.meta["format"] == "dicom" and v.meta["modality"].startswith("CT")
    assert v.data.dtype == np.int16
    assert sha16(v.data) == "74011a3339b1a56c"  # rescaled back from stored + 1024
    assert v.spacing == pytest.approx((3.2, 3.2, 1.5))
    one = sorted(dicom_series.iterdir())[7]
    assert np.array_equal(mspp.load(one).data, headsq.data)  # one file stands for its series


def test_dicom_hounsfield_and_fractional_slope(tmp_path, rng):
    hu = rng.integers(-1024, 2000, (4, 6, 5)).astype(np.int16)
    write_dicom_series(tmp_path / "a", hu, spacing=(0.7, 0.7, 2.0), intercept=-1024)
    v = mspp.load(tmp_path / "a")
    assert np.array_equal(v.data, hu) and v.value_range[0] == hu.min()
    write_dicom_series(tmp_path / "b", hu.astype(float), intercept=-1024, slope=0.5)
    w = mspp.load(tmp_path / "b")
    assert w.data.dtype == np.float32 and np.array_equal(w.data, hu.astype(np.float32))


# -- TIFF --------------------------------------------------------------------------------------


def test_tiff_stack_and_folder(tmp_path, headsq):
    a = np.asarray(headsq.data)
    tifffile.imwrite(
        tmp_path / "stack.tif",
        a,
        imagej=True,
        resolution=(1 / 3.2, 1 / 3.2),
        metadata={"spacing": 1.5, "unit": "mm"},
    )
    v = mspp.load(tmp_path / "stack.tif")
    assert v.meta["format"] == "tiff" and sha16(v.data) == "74011a3339b1a56c"
    assert v.spacing == pytest.approx((3.2, 3.2, 1.5))
    folder = tmp_path / "slices"
    folder.mkdir()
    for z in range(a.shape[0]):  # names that sort wrongly as text: 1, 10, 100, 2...
        tifffile.imwrite(folder / f"s{z + 1}.tif", a[z])
    w = mspp.load(folder)
    assert sha16(w.data) == "74011a3339b1a56c" and "93 slice files" in w.meta["layout"]


# -- raw ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("endian", ["little", "big"])
def test_raw_with_options_is_memory_mapped(tmp_path, rng, endian):
    a = rng.integers(0, 60000, (3, 4, 5)).astype(np.uint16)
    path = tmp_path / "v.raw"
    path.write_bytes(
        b"HEADER" + a.astype(a.dtype.newbyteorder("<" if endian == "little" else ">")).tobytes()
    )
    opts = mspp.ReadOptions(
        dims=(5, 4, 3), dtype="uint16", endian=endian, header_bytes=6, spacing=(1, 1, 2)
    )
    v = mspp.load(path, opts)
    assert isinstance(v.data, np.memmap) or isinstance(v.data.base, np.memmap)
    assert np.array_equal(v.data, a) and v.spacing == (1.0, 1.0, 2.0)


def test_raw_sidecar(tmp_path, rng):
    a = rng.random((2, 3, 4)).astype(np.float32)
    (tmp_path / "v.raw").write_bytes(a.tobytes())
    (tmp_path / "v.raw.json").write_text(
        json.dumps({"dims": [4, 3, 2], "dtype": "float32", "spacing": [1, 2, 3]})
    )
    v = mspp.load(tmp_path / "v.raw")
    assert np.array_equal(v.data, a) and v.spacing == (1.0, 2.0, 3.0)
    assert detect(tmp_path / "v.raw").name == "raw"


# -- VTK, SLC ----------------------------------------------------------------------------------

VTI_MODES = ["ascii", "binary", "binary-zlib", "appended-raw", "appended-zlib", "appended-base64"]


@pytest.mark.parametrize("mode", VTI_MODES)
@pytest.mark.parametrize("header", ["UInt32", "UInt64"])
def test_vti_variants(tmp_path, rng, mode, header):
    a = rng.integers(-500, 3000, (5, 7, 9)).astype(np.int16)
    write_vti(tmp_path / "v.vti", a, mode, spacing=(0.5, 1, 2), header=header)
    v = mspp.load(tmp_path / "v.vti")
    assert np.array_equal(v.data, a) and v.spacing == (0.5, 1.0, 2.0)


@pytest.mark.parametrize("binary", [False, True])
def test_legacy_vtk_ascii_and_binary(tmp_path, rng, binary):
    a = rng.random((3, 4, 5)).astype(np.float32)
    write_legacy_vtk(tmp_path / "v.vtk", a, binary, spacing=(1, 2, 3))
    v = mspp.load(tmp_path / "v.vtk")
    assert np.array_equal(v.data, a) and v.spacing == (1.0, 2.0, 3.0)


@pytest.mark.parametrize("compressed", [False, True])
def test_slc_raw_and_run_length(tmp_path, datasets, compressed):
    a = np.asarray(mspp.load(datasets / "nut.nrrd").data)
    write_slc(tmp_path / "n.slc", a, compressed)
    assert sha16(mspp.load(tmp_path / "n.slc").data) == "26996431ccf4e915"


# -- detection and orientation -----------------------------------------------------------------


def test_content_wins_over_extension(tmp_path, rng):
    a = rng.random((2, 3, 4)).astype(np.float32)
    np.save(tmp_path / "x.npy", a)
    (tmp_path / "x.npy").rename(tmp_path / "looks.nrrd")
    v = mspp.load(tmp_path / "looks.nrrd")
    assert v.meta["format"] == "npy" and np.array_equal(v.data, a)


def test_spacing_override(datasets):
    v = mspp.load(datasets / "nut.nrrd", mspp.ReadOptions(spacing=(1, 1, 2.5)))
    assert v.spacing == (1.0, 1.0, 2.5) and "given" in v.meta["spacing"]


def test_to_world_axes_permutes_and_flips(rng):
    a = rng.random((2, 3, 4))  # [z][y][x]
    # index x runs along -z, index y along +x, index z along +y (spacings 1, 2, 3)
    axes = np.array([[0, 2.0, 0], [0, 0, 3.0], [-1.0, 0, 0]])
    out, spacing, note = to_world_axes(a, axes)
    assert out.shape == (4, 2, 3) and spacing == (2.0, 3.0, 1.0)
    # world (x, y, z) = (iy, iz, nx - 1 - ix)
    for ix, iy, iz in [(0, 0, 0), (3, 2, 1), (1, 2, 0)]:
        assert out[3 - ix, iz, iy] == a[iz, iy, ix]
    assert "flipped" in note
