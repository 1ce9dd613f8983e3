"""Fused MSPP (ALGORITHMS.md §7): equal to half-angle for hard shadows; early ray termination
and empty-space skipping change the picture by no more than their stated tolerances."""

from __future__ import annotations

import numpy as np
import pytest

import mspp
from mspp import Camera
from mspp.emptyspace import block_min_max, occupancy

from .test_render import LIGHTS, _synthetic, synthetic_scene

EXACT = dict(early_termination=1.0, skip_empty=False)


@pytest.mark.parametrize("lighting", list(LIGHTS))
def test_fused_equals_half_angle_synthetic(make_renderer, lighting):
    vol, r = _synthetic(), make_renderer((96, 80))
    kw = synthetic_scene(LIGHTS[lighting])
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in (1, 3, 4, 13, 28, 32, 33, 64):
        img = r.render(vol, method="mspp-fused", slices_per_pass=n, **EXACT, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, f"n={n}"
        assert r.stats.passes == 2 * -(-96 // n) + 1
    off = r.render(vol, method="half-angle", **{**kw, "shadows": False}).astype(int)
    img = r.render(vol, method="mspp-fused", slices_per_pass=8, shadows=False, **EXACT, **kw)
    assert np.abs(img.astype(int) - off).max() <= 2


def test_fused_equals_half_angle_engine(make_renderer, datasets):
    vol = mspp.load(datasets / "engine.nrrd")
    r = make_renderer((128, 128))
    kw = dict(tf="engine", slices=128, light_size=128)
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in (2, 8, 32):
        img = r.render(vol, method="mspp-fused", slices_per_pass=n, **EXACT, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, f"n={n}"


def test_empty_space_skipping_is_exact(make_renderer, datasets):
    """Blocks are grown by a voxel for trilinear reach, so skipping changes nothing."""
    vol = mspp.load(datasets / "engine.nrrd")
    r = make_renderer((128, 128))
    kw = dict(
        tf="engine",
        slices=128,
        light_size=128,
        method="mspp-fused",
        slices_per_pass=16,
        early_termination=1.0,
    )
    a = r.render(vol, skip_empty=False, **kw).astype(int)
    b = r.render(vol, skip_empty=True, **kw).astype(int)
    assert np.abs(a - b).max() == 0


@pytest.mark.parametrize("lighting", list(LIGHTS))
def test_empty_space_skipping_is_exact_across_gaps(make_renderer, lighting):
    """Two blobs with empty blocks between them inside the occupied box, and fine slices: one
    lookup of the grown grid answers for several samples (up to a block of travel) there."""
    z, y, x = np.mgrid[0:48, 0:48, 0:64].astype(np.float32)
    a = np.exp(-(((x - 12) ** 2 + (y - 14) ** 2 + (z - 12) ** 2) / 40.0))
    a += np.exp(-(((x - 50) ** 2 + (y - 34) ** 2 + (z - 36) ** 2) / 40.0))
    vol = mspp.Volume(a, window=(0.0, 1.0))
    tf = mspp.TransferFunction(
        color=((0, 1, 0.6, 0.2), (1, 0.9, 0.9, 1)), opacity=((0, 0), (0.3, 0), (0.6, 0.5), (1, 1))
    )
    r = make_renderer((96, 80))
    kw = dict(
        tf=tf,
        camera=Camera(azimuth=20, elevation=30),
        light=LIGHTS[lighting],
        slices=400,
        light_size=96,
        method="mspp-fused",
        slices_per_pass=24,
        early_termination=1.0,
    )
    a_img = r.render(vol, skip_empty=False, **kw).astype(int)
    b_img = r.render(vol, skip_empty=True, **kw).astype(int)
    assert np.abs(a_img - b_img).max() == 0
    # the test would prove little without empty blocks inside the box
    occ = occupancy(*block_min_max(vol.data), tf.lut(), vol.effective_window)
    idx = np.argwhere(occ)
    box = occ[tuple(slice(lo, hi + 1) for lo, hi in zip(idx.min(0), idx.max(0), strict=True))]
    assert box.mean() < 0.5


@pytest.mark.parametrize("threshold", [0.95, 0.99])
def test_early_termination_within_its_tolerance(make_renderer, threshold):
    """A ray stops once its opacity reaches the threshold: the rest could add at most
    (1 - threshold) of full scale, plus one step of 8-bit rounding."""
    vol, r = _synthetic(), make_renderer((96, 80))
    opaque = mspp.TransferFunction(
        color=((0, 1, 0.9, 0.8), (1, 1, 1, 1)), opacity=((0, 0), (0.1, 0.0), (0.3, 0.6), (1, 1))
    )
    kw = dict(
        tf=opaque,
        slices=96,
        light_size=96,
        method="mspp-fused",
        slices_per_pass=8,
        skip_empty=False,
        light=LIGHTS["front-to-back"],
    )
    a = r.render(vol, early_termination=1.0, **kw).astype(int)
    b = r.render(vol, early_termination=threshold, **kw).astype(int)
    diff = np.abs(a - b).max()
    assert diff <= np.ceil((1 - threshold) * 255) + 1
    if threshold == 0.95:
        assert diff > 0  # it really terminated somewhere


def test_fused_range_of_slices_per_pass(make_renderer):
    r = make_renderer((16, 16))
    with pytest.raises(mspp.InputError, match=r"\[1, 64\]"):
        r.render(_synthetic(), method="mspp-fused", slices_per_pass=65)
