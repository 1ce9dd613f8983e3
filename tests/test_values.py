"""Values and geometry on the GPU: every dtype keeps its precision, NaN/Inf are masked,
anisotropic spacing shapes the box, oversized volumes are downsampled with a warning, and
constant or 1-voxel-thin volumes render."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import mspp
from mspp import Camera, DirectionalLight, TransferFunction, Volume
from mspp.errors import MsppWarning
from mspp.gpu.upload import plan_upload
from mspp.info import nonfinite_counts

RAMP_TF = TransferFunction(color=((0, 0, 0, 0), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))


def ortho(half_height=0.5, **kw) -> Camera:
    fov = 30.0
    return Camera(
        projection="orthographic",
        fov=fov,
        distance=half_height / math.tan(math.radians(fov / 2)),
        **kw,
    )


DTYPE_BASES = [
    ("uint8", 10),
    ("int8", -100),
    ("uint16", 40000),
    ("int16", -20000),
    ("uint32", 4_000_000_000),
    ("int32", -2_000_000_000),
    ("float32", 1000.0),
    ("float64", 1e6),
]


@pytest.mark.parametrize("dtype,base", DTYPE_BASES, ids=[d for d, _ in DTYPE_BASES])
def test_low_bits_reach_the_image(make_renderer, dtype, base):
    """16 values one apart, a window just around them: each column of an orthographic MIP
    shows its own value exactly (s = (i + 1/2) / 16), as no 8-bit rounding could."""
    a = np.broadcast_to(base + np.arange(16), (4, 16, 16)).astype(dtype)
    v = Volume(a, window=(base - 0.5, base + 15.5))
    r = make_renderer((16, 16))
    with warnings.catch_warnings():
        warnings.simplefilter("error", MsppWarning)  # exact: no warning either
        img = r.render(v, tf=RAMP_TF, method="mip", camera=ortho(azimuth=0, elevation=0), slices=8)
    expected = np.round((np.arange(16) + 0.5) / 16 * 255)
    assert np.array_equal(img[8, :, 0], expected)
    if np.dtype(dtype).itemsize == 2:  # the same data rounded to 8 bits shows one level
        coarse = (a.astype(np.int64) >> 8 << 8).astype(dtype)
        img8 = r.render(
            Volume(coarse, window=v.window),
            tf=RAMP_TF,
            method="mip",
            camera=ortho(azimuth=0, elevation=0),
            slices=8,
        )
        assert len(np.unique(img8[8, :, 0])) == 1 and not np.array_equal(img8, img)


def test_upload_formats_are_exact_or_warn():
    z = np.zeros((2, 2, 2))
    assert plan_upload(Volume(z.astype(np.int16))).dtype == "nu2"
    assert plan_upload(Volume(z.astype(np.uint16))).dtype == "nu2"
    assert plan_upload(Volume(z.astype(np.int8))).dtype == "f1"
    small = Volume(np.array([0, 70000], np.int32).repeat(4).reshape(2, 2, 2))
    assert plan_upload(small).dtype == "f4" and "exact" in plan_upload(small).description
    wide = Volume(np.array([0, 2**30 + 1], np.int32).repeat(4).reshape(2, 2, 2), name="w")
    with pytest.warns(MsppWarning, match="2\\*\\*24"):
        assert plan_upload(wide).dtype == "f4"
    assert "float64" in plan_upload(Volume(z)).description
    # the offset puts int16's full range exactly onto unorm16
    extremes = Volume(np.array([-32768, 32767], np.int16).repeat(4).reshape(2, 2, 2))
    up = plan_upload(extremes)
    assert up.array.min() == 0 and up.array.max() == 65535 and up.texel_offset == -32768


def test_nan_and_inf_are_masked_not_filtered(make_renderer, rng):
    """Value 0.85 everywhere, a fifth of the voxels NaN or Inf. Masked, every sample still reads
    0.85, so only the colour of s >= 0.7 (red) appears; a NaN filtered into its neighbours
    would pull s down into the green part of the transfer function."""
    a = np.full((24, 24, 24), 0.85, np.float32)
    bad = rng.random(a.shape) < 0.2
    a[bad] = np.where(rng.random(a.shape) < 0.5, np.nan, np.inf)[bad]
    v = Volume(a, window=(0.0, 1.0))
    tf = TransferFunction(
        color=((0, 0, 1, 0), (0.65, 0, 1, 0), (0.7, 1, 0, 0), (1, 1, 0, 0)),
        opacity=((0, 0.3), (1, 0.3)),
    )
    r = make_renderer((48, 48))
    img = r.render(
        v,
        tf=tf,
        camera=ortho(0.9, azimuth=30, elevation=20),
        slices=64,
        shadows=False,
        background=(0, 0, 0),
    )
    assert img[..., 0].max() > 100 and img[..., 1].max() == 0
    assert plan_upload(v).masked and nonfinite_counts(v) == (
        int(np.isnan(a).sum()),
        int(np.isinf(a).sum()),
    )


def test_anisotropic_spacing_shapes_the_box(make_renderer, headsq):
    """headsq_quarter: 64 x 64 x 93 voxels of 3.2 x 3.2 x 1.5 = 204.8 x 204.8 x 139.5 mm.
    Seen along x (orthographic), the drawn box is 139.5 wide (z) and 204.8 high (y)."""
    opaque = TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))
    r = make_renderer((128, 128))
    img = r.render(
        headsq.with_window((0, 4000)),
        tf=opaque,
        method="mip",
        camera=ortho(0.5, azimuth=90, elevation=0),
        slices=64,
        background=(0, 0, 0),
    )
    mask = img[..., 0] > 0
    cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
    width, height = cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1
    assert height == 128 and abs(width - 128 * 139.5 / 204.8) <= 1.5


def test_max_size_downsamples_with_a_warning(datasets):
    with pytest.warns(MsppWarning, match="downsampled by 4 to 64 x 64 x 32"):
        v = mspp.load(datasets / "engine.nrrd", max_size=64)
    assert v.dims == (64, 64, 32) and v.spacing == (4.0, 4.0, 4.0)
    assert v.data.dtype == np.uint8 and "downsampled" in v.meta


def test_renderer_budget_downsamples_not_crashes(make_renderer, rng):
    a = rng.integers(0, 255, (128, 128, 128)).astype(np.uint8)  # 2 MiB of texture
    r = make_renderer((32, 32))
    with pytest.warns(MsppWarning, match="memory budget"):
        img = r.render(Volume(a), slices=16, max_volume_mib=1)
    assert img.shape == (32, 32, 4)
    assert r.executor.textures["volume"].size == (64, 64, 64)
    assert r.max_texture_size >= 256  # GL_MAX_3D_TEXTURE_SIZE (2048 on llvmpipe)


@pytest.mark.parametrize(
    "shape", [(1, 24, 24), (24, 1, 24), (24, 24, 1), (1, 1, 24), (1, 1, 1)], ids=str
)
def test_thin_volumes_render(make_renderer, shape):
    v = Volume(np.full(shape, 100, np.uint16))
    r = make_renderer((32, 32))
    tf = TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0.9), (1, 0.9)))
    light = DirectionalLight(ambient=1.0)
    img = r.render(
        v,
        tf=tf,
        slices=32,
        background=(0, 0, 0),
        light=light,
        camera=Camera(azimuth=30, elevation=30),
    )
    assert img.shape == (32, 32, 4)
    if shape != (1, 1, 1):
        assert img[..., 0].max() > 0  # something is drawn


def test_constant_volume_renders(make_renderer):
    """The suggested window puts the value at its top, where the default transfer function is
    opaque: the box shows (``v .. v + 1``, the full window, puts it at s = 0, opacity 0)."""
    v = Volume(np.full((8, 8, 8), 7.0, np.float32))
    assert v.full_window == (7.0, 8.0) and v.suggested_window() == (6.0, 7.0)
    assert v.effective_window == (6.0, 7.0)  # the auto window
    img = make_renderer((32, 32)).render(v, slices=16, background=(0, 0, 0))
    assert img.shape == (32, 32, 4) and img[16, 16, :3].min() > 20


def test_few_levels_are_spread_over_the_format():
    """A mask or labels in 8 / 16 bits: the levels are spread over the format (exactly), so
    filtering interpolates between them (llvmpipe keeps a filtered unorm texel to its levels)."""
    mask = np.zeros((4, 4, 4), np.uint8)
    mask[1:3] = 1
    up = plan_upload(Volume(mask))
    assert up.dtype == "f1" and up.texel_scale == 1.0 and up.texel_offset == 0.0
    assert np.array_equal(up.array, mask * 255)
    labels = (mask * 7 + 100).astype(np.int16)  # 100 and 107
    up = plan_upload(Volume(labels))
    k = 65535 // 7
    assert up.dtype == "nu2" and np.array_equal(up.array, (labels.astype(np.int64) - 100) * k)
    texel = up.array / 65535.0
    assert np.allclose(texel * up.texel_scale + up.texel_offset, labels)
    wide = np.array([0, 200], np.uint8).repeat(32).reshape(4, 4, 4)
    assert np.array_equal(plan_upload(Volume(wide)).array, wide)  # span > half: as it was
