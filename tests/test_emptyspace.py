"""Empty-space skipping grid (NumPy): a block marked empty holds no value, in its grown
neighbourhood, with a non-zero interpolated transfer-function opacity."""

from __future__ import annotations

import numpy as np

from mspp import TransferFunction, Volume
from mspp.emptyspace import BLOCK, block_min_max, dilate, occupancy, occupied_bounds


def test_block_min_max_matches_brute_force(rng):
    a = rng.integers(0, 255, size=(20, 17, 9)).astype(np.uint8)
    mn, mx = block_min_max(a)
    assert mn.shape == mx.shape == (3, 3, 2)
    for z, y, x in np.ndindex(mn.shape):
        sl = a[
            max(z * BLOCK - 1, 0) : z * BLOCK + BLOCK + 1,
            max(y * BLOCK - 1, 0) : y * BLOCK + BLOCK + 1,
            max(x * BLOCK - 1, 0) : x * BLOCK + BLOCK + 1,
        ]
        assert mn[z, y, x] == sl.min() and mx[z, y, x] == sl.max()


def test_empty_blocks_really_are_empty(rng):
    z, y, x = np.mgrid[0:40, 0:36, 0:44]
    a = (255 * np.exp(-((x - 30) ** 2 + (y - 12) ** 2 + (z - 25) ** 2) / 60.0)).astype(np.uint8)
    vol = Volume(a, window=(0, 255))
    tf = TransferFunction(
        color=((0, 1, 1, 1), (1, 1, 1, 1)),
        opacity=((0, 0), (0.6, 0), (0.65, 0.3), (0.7, 0), (1, 0)),
    )
    lut = tf.lut()
    mn, mx = block_min_max(a)
    occ = occupancy(mn, mx, lut, (0.0, 255.0))
    assert 0 < occ.mean() < 0.5
    s_grid = np.linspace(0, 1, 256)
    for bz, by, bx in zip(*np.nonzero(~occ), strict=True):
        block = a[
            max(bz * BLOCK - 1, 0) : bz * BLOCK + BLOCK + 1,
            max(by * BLOCK - 1, 0) : by * BLOCK + BLOCK + 1,
            max(bx * BLOCK - 1, 0) : bx * BLOCK + BLOCK + 1,
        ]
        s = np.linspace(block.min(), block.max(), 64) / 255.0  # every value trilinear can make
        assert np.interp(s, s_grid, lut[:, 3]).max() == 0.0
    lo, hi = occupied_bounds(occ, vol.dims, vol.extents)
    # the blob's centre (x 30, y 12, z 25) lies inside, the far corner outside
    centre = ((np.array([30.5, 12.5, 25.5]) / vol.dims) - 0.5) * vol.extents
    assert np.all(lo <= centre) and np.all(centre <= hi)
    assert np.any(lo > -0.5 * vol.extents) or np.any(hi < 0.5 * vol.extents)
    assert occupied_bounds(np.zeros_like(occ), vol.dims, vol.extents) is None


def test_dilate_matches_brute_force(rng):
    occ = rng.random((5, 7, 6)) < 0.08
    grown = dilate(occ)
    for z, y, x in np.ndindex(occ.shape):
        near = occ[max(z - 1, 0) : z + 2, max(y - 1, 0) : y + 2, max(x - 1, 0) : x + 2]
        assert grown[z, y, x] == near.any()
    assert not dilate(np.zeros((3, 3, 3), dtype=bool)).any()
