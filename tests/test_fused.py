"""Fused MSPP (ALGORITHMS.md §7): equal to half-angle for hard shadows; early ray termination
and empty-space skipping change the picture by no more than their stated tolerances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mspp
from mspp import Camera, DirectionalLight, PointLight
from mspp.emptyspace import block_min_max, occupancy
from mspp.methods import METHODS

from .test_render import LIGHTS, SYN_TF, _synthetic, synthetic_scene

EXACT = dict(early_termination=1.0, skip_empty=False)
EQUAL = [(m.name, m.default_slices_per_pass) for m in METHODS.values() if m.equals_half_angle]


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


def test_fused_equals_half_angle_issue_view(make_renderer, datasets):
    """Issue 12.9: Engine at half resolution, orthographic, a light fixed to the volume. Rays
    that graze a box face put a sample on it, and whether half-angle took it hung on the
    rasteriser's rounding of the slice polygons' edges (a whole sample: 3/255 here, 5/255 and
    more in other views) where fused MSPP's ray / box test decides exactly."""
    with pytest.warns(mspp.MsppWarning, match="downsampled"):
        vol = mspp.load(datasets / "engine.nrrd", max_size=128)
    r = make_renderer((128, 128))
    kw = dict(
        tf="engine",
        camera=Camera(azimuth=40, elevation=30, projection="orthographic"),
        light=DirectionalLight(direction=(0.6, -0.5, 1.0), space="world"),
        slices=128,
        light_size=128,
        early_termination=1.0,
    )
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in (1, 16, 64):
        for skip in (False, True):
            img = r.render(vol, method="mspp-fused", slices_per_pass=n, skip_empty=skip, **kw)
            assert np.abs(img.astype(int) - ref).max() <= 2, f"n={n} skip_empty={skip}"
    img = r.render(vol, method="mspp", slices_per_pass=4, **kw).astype(int)
    assert np.abs(img - ref).max() <= 2


def _faces_volume() -> mspp.Volume:
    """Structure up to every face of the box, so that the sample a ray takes where it enters
    the box (or the light's ray, where it enters) counts."""
    z, y, x = np.mgrid[0:20, 0:24, 0:28].astype(np.float32)
    a = 0.5 + 0.25 * np.sin(0.7 * x + 0.3 * z) + 0.25 * np.cos(0.5 * y - 0.6 * z)
    return mspp.Volume(a, spacing=(1.0, 1.1, 1.3), window=(0.0, 1.0))


_FACES = _faces_volume()
_angles = st.floats(-180.0, 180.0, allow_nan=False)
_unit_vectors = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: np.linalg.norm(v) > 0.2)


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    azimuth=_angles,
    elevation=st.floats(-85.0, 85.0),
    direction=_unit_vectors,
    point=st.booleans(),
    orthographic=st.booleans(),
    n=st.integers(1, 64),
)
def test_equal_to_half_angle_random_views(
    make_renderer, azimuth, elevation, direction, point, orthographic, n
):
    """Any view, any light: the methods that must equal half-angle do (2/255), fused MSPP at
    any n. A box with structure on its faces: every grazing ray's sample on a face counts."""
    d = np.asarray(direction) / np.linalg.norm(direction)
    if point:  # outside the bounding sphere (radius below 0.9 here)
        light = PointLight(position=tuple(1.6 * d), space="world")
    else:
        light = DirectionalLight(direction=tuple(d), space="world")
    camera = Camera(
        azimuth=azimuth,
        elevation=elevation,
        projection="orthographic" if orthographic else "perspective",
    )
    r = make_renderer((56, 48))
    kw = dict(tf=SYN_TF, camera=camera, light=light, slices=40, light_size=48, **EXACT)
    ref = r.render(_FACES, method="half-angle", **kw).astype(int)
    for name, example in [*EQUAL, ("mspp-fused", n)]:
        img = r.render(_FACES, method=name, slices_per_pass=example, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, f"{name} n={example}"
    r.release()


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
