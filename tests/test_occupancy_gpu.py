"""Empty-space blocks on the GPU (mspp.gpu.occupancy) equal NumPy's (mspp.emptyspace), which
equal the brute-force definition; a renderer that computes them on the GPU draws the image it
draws with NumPy's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mspp import TransferFunction, Volume
from mspp.emptyspace import block_min_max
from mspp.frame import SHADERS
from mspp.gpu.occupancy import BlockReducer, gpu_exact
from mspp.gpu.upload import plan_upload

DTYPES = ("uint8", "int8", "uint16", "int16", "int32", "int64", "float32", "float64", "mask")


def brute(a: np.ndarray, block: int):
    """min / max over each block grown by one voxel, the definition block_min_max keeps."""
    shape = [-(-s // block) for s in a.shape]
    mn, mx = np.empty(shape), np.empty(shape)
    for z, y, x in np.ndindex(*shape):
        cell = a[
            max(z * block - 1, 0) : z * block + block + 1,
            max(y * block - 1, 0) : y * block + block + 1,
            max(x * block - 1, 0) : x * block + block + 1,
        ]
        mn[z, y, x], mx[z, y, x] = cell.min(), cell.max()
    return mn, mx


def volume_of(kind: str, shape, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "mask":  # few levels: the stretched unorm upload
        return rng.integers(0, 3, shape).astype(np.uint8)
    if kind.startswith("float"):
        a = rng.normal(0, 100, shape).astype(kind)
        if seed % 3 == 0:  # NaN / Inf voxels: the masked two-channel upload
            a.flat[rng.integers(0, a.size, max(1, a.size // 10))] = np.nan
            a.flat[0] = np.inf
        if kind == "float64" and seed % 2:
            a = a * 1e300  # beyond float32: scaled by a power of two
        return a
    info = np.iinfo(kind)
    lo, hi = max(info.min, -(10**6)), min(info.max, 10**6)
    return rng.integers(lo, hi, shape, endpoint=True).astype(kind)


@settings(max_examples=80, deadline=None)
@given(
    kind=st.sampled_from(DTYPES),
    shape=st.tuples(*[st.integers(1, 19)] * 3),
    block=st.integers(1, 9),
    seed=st.integers(0, 2**16),
)
def test_numpy_blocks_are_the_definition(kind, shape, block, seed):
    """Every dtype, float data as its texture holds it: divided by the upload's texel scale
    in float32, NaN and Inf as 0, the results multiplied back."""
    a = volume_of(kind, shape, seed)
    scale = plan_upload(Volume(a)).texel_scale if a.dtype.kind == "f" else 1.0
    mn, mx = block_min_max(a, scale, block=block)
    texels = a
    if a.dtype.kind == "f":
        with np.errstate(over="ignore"):
            texels = (a / scale).astype(np.float32)
        texels[~np.isfinite(texels)] = 0
    bmn, bmx = brute(texels, block)
    assert np.array_equal(mn, bmn * scale) and np.array_equal(mx, bmx * scale)


@pytest.fixture
def reducer(gl):
    r = BlockReducer(gl, SHADERS)
    yield r
    r.release()


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    kind=st.sampled_from(DTYPES),
    shape=st.tuples(*[st.integers(1, 21)] * 3),
    block=st.integers(1, 9),
    seed=st.integers(0, 2**16),
)
def test_gpu_blocks_equal_numpy(gl, reducer, kind, shape, block, seed):
    vol = Volume(volume_of(kind, shape, seed))
    up = plan_upload(vol)
    assert gpu_exact(up, vol)
    tex = gl.texture3d(vol.dims, up.components, dtype=up.dtype, alignment=1)
    try:
        tex.write(np.ascontiguousarray(up.array))
        mn, mx = reducer.min_max(tex, vol.dims, up, block=block)
    finally:
        tex.release()
    nmn, nmx = block_min_max(vol.data, up.texel_scale, block=block)
    assert np.array_equal(mn, nmn) and np.array_equal(mx, nmx)


def test_wide_integers_stay_on_numpy():
    a = np.array([0, 2**25 + 1], dtype=np.int64).reshape(1, 1, 2)
    vol = Volume(a)
    with pytest.warns(Warning):
        up = plan_upload(vol)
    assert not gpu_exact(up, vol)  # float32 rounds them: NumPy's grid is used


def test_renderer_gpu_blocks_give_the_same_image(make_renderer, rng):
    z, y, x = np.mgrid[0:40, 0:36, 0:44]
    a = (255 * np.exp(-((x - 30) ** 2 + (y - 12) ** 2 + (z - 25) ** 2) / 60.0)).astype(np.uint8)
    tf = TransferFunction(
        color=((0, 1, 0.8, 0.6), (1, 1, 1, 1)), opacity=((0, 0), (0.3, 0), (0.5, 0.6), (1, 0.8))
    )
    images = {}
    for where in ("numpy", "gpu"):
        r = make_renderer((48, 48))
        r.occupancy = where
        images[where] = r.render(Volume(a), tf=tf, window=(0, 255), method="mspp-fused")
        assert r._slot.blocks is not None
    assert np.array_equal(images["numpy"], images["gpu"])
    with pytest.raises(Exception, match="occupancy must be"):
        make_renderer().occupancy = "cuda"
