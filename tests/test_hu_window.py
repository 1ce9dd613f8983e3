"""The ``auto`` window of CT in Hounsfield units is the ``ct-bone`` preset's (it shows bone and
contrast); other data keep the histogram rule."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import mspp
from mspp import Volume
from mspp.cli import main

BONE = (-500.0, 1300.0)


def _ct(rng, shape=(40, 64, 64), pad=None) -> np.ndarray:
    """Air (-1000) around a soft-tissue cylinder (40 HU) with a bone rod (1000 HU) and a
    contrast-filled vessel (300 HU), with noise; ``pad`` fills the corners outside a round
    field of view."""
    nz, ny, nx = shape
    _, y, x = np.mgrid[0:nz, 0:ny, 0:nx]
    r = np.hypot(x - nx / 2, y - ny / 2)
    hu = np.full(shape, -1000.0)
    hu[r < 24] = 40.0
    hu[np.hypot(x - 26, y - 32) < 5] = 1000.0
    hu[np.hypot(x - 40, y - 30) < 3] = 300.0
    hu += rng.normal(0, 15, shape)
    if pad is not None:
        hu[r > 31] = pad
    return hu


def test_synthetic_hu_gets_the_bone_window(rng):
    hu = _ct(rng)
    for data in (hu.astype(np.int16), hu.astype(np.float32), _ct(rng, pad=-3024).astype(np.int16)):
        v = Volume(data)
        assert v.looks_like_hu() and v.suggested_window() == BONE == v.effective_window
    # clipped below at 0 (air and fat gone), as some published volumes are: still HU
    clipped = np.clip(hu, 0, 2000).astype(np.int16)
    assert Volume(clipped).looks_like_hu()


def test_other_data_keep_the_histogram_rule(rng):
    hu = _ct(rng)
    offset = Volume((hu + 1024).astype(np.uint16))  # unsigned (an offset CT): not HU
    assert not offset.looks_like_hu() and offset.suggested_window()[0] > 0
    shifted = Volume((hu + 1024).astype(np.int16))  # signed type, but air at +24
    assert not shifted.looks_like_hu() and shifted.suggested_window() != BONE
    # an MRI-like signed volume: a background of zeros, tissue at a few hundred
    mri = np.zeros((40, 64, 64), np.int16)
    mri[8:32, 12:52, 12:52] = rng.normal(600, 80, (24, 40, 40)).astype(np.int16)
    mri[8:32, 12:52, 12:52][:, :, :10] = 1500
    assert not Volume(mri).looks_like_hu()
    small = Volume(np.clip(hu, -1000, 0).astype(np.int16))  # air, nothing above 0
    assert not small.looks_like_hu()


def test_datasets(datasets, headsq):
    stent = mspp.load(datasets / "stent_ct.nrrd")  # HU clipped to 0..2000
    assert stent.looks_like_hu() and stent.effective_window == BONE
    assert not headsq.looks_like_hu()  # air near 0, soft tissue near 1000: an offset scale
    for name in ("tooth", "engine"):
        v = mspp.load(datasets / f"{name}.nrrd")
        assert not v.looks_like_hu() and v.suggested_window() != BONE


def test_cli_default_is_the_bone_window_on_ct(tmp_path, gl, datasets, capsys):
    src = str(datasets / "stent_ct.nrrd")
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    common = ["--size", "64x64", "--slices", "48", "--light-size", "64", "--tf", "ct-bone"]
    assert main(["render", src, "-o", str(a), *common]) == 0
    assert main(["render", src, "-o", str(b), *common, "--window", "ct-bone"]) == 0
    assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))
    capsys.readouterr()
    assert main(["info", src]) == 0
    assert "-500,1300 (ct-bone: the data look like CT in HU)" in capsys.readouterr().out


@pytest.mark.parametrize("hu_like", [True, False])
def test_looks_like_hu_costs_one_sample(hu_like, rng):
    # a constant volume and an empty sample never count as HU
    assert not Volume(np.full((4, 4, 4), -1000, np.int16)).looks_like_hu()
    data = _ct(rng).astype(np.int16) if hu_like else _ct(rng).astype(np.int16) + 1024
    assert Volume(data).looks_like_hu() is hu_like
