"""Readers: NRRD (attached, detached, spacing) and NumPy; clear errors for unreadable input."""

from __future__ import annotations

import hashlib

import nrrd
import numpy as np
import pytest

import mspp


def test_shared_nrrd_matches_listed_checksum_and_spacing(datasets):
    v = mspp.load(datasets / "headsq_quarter.nrrd")
    assert v.data.shape == (93, 64, 64) and v.data.dtype == np.int16
    assert v.dims == (64, 64, 93)
    assert v.spacing == pytest.approx((3.2, 3.2, 1.5))
    digest = hashlib.sha256(np.ascontiguousarray(v.data).astype("<i2").tobytes()).hexdigest()
    assert digest.startswith("74011a3339b1a56c")  # DATASETS.md


def test_embedded_default_is_headsq(datasets):
    a, b = mspp.default_volume(), mspp.load(datasets / "headsq_quarter.nrrd")
    assert np.array_equal(a.data, b.data) and a.spacing == b.spacing


@pytest.mark.parametrize("detached", [False, True])
def test_nrrd_round_trip(tmp_path, rng, detached):
    a = rng.integers(0, 4000, size=(5, 6, 7)).astype(np.uint16)
    path = tmp_path / ("v.nhdr" if detached else "v.nrrd")
    header = {"spacings": [0.5, 0.75, 2.0]}
    nrrd.write(str(path), a, header, index_order="C", detached_header=detached)
    v = mspp.load(path)
    assert np.array_equal(v.data, a) and v.data.dtype == np.uint16
    assert v.spacing == (0.5, 0.75, 2.0)


def test_npy_and_npz(tmp_path, rng):
    a = rng.random((3, 4, 5)).astype(np.float32)
    np.save(tmp_path / "a.npy", a)
    np.savez(tmp_path / "a.npz", vol=a)
    for name in ("a.npy", "a.npz"):
        v = mspp.load(tmp_path / name)
        assert np.array_equal(v.data, a) and v.spacing == (1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    "name,content,message",
    [
        (
            "x.nrrd",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\nab",
            "cannot read NRRD",
        ),
        ("x.nrrd", b"not a nrrd at all", "cannot read NRRD"),
        ("x.npy", b"\x93NUMPY\x01\x00garbage", "cannot read NumPy"),
        ("x.vol", b"", "unknown volume format"),
    ],
)
def test_bad_files_raise_input_error(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(mspp.InputError, match=message):
        mspp.load(path)


def test_wrong_dimensionality(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros((4, 4)))
    with pytest.raises(mspp.InputError, match="3-D"):
        mspp.load(tmp_path / "flat.npy")
    with pytest.raises(mspp.InputError, match="directory"):
        mspp.load(tmp_path)
