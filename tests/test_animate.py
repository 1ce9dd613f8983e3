"""Turntables: frame count, orbit, GIF and MP4 written atomically."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

import mspp
from mspp.animate import orbit, write_turntable

from .test_render import SYN_TF, _synthetic


def test_orbit_is_a_full_turn():
    cams = orbit(mspp.Camera(azimuth=10, elevation=5), 8)
    assert [c.azimuth for c in cams] == [10 + 45 * k for k in range(8)]
    assert all(c.elevation == 5 for c in cams)


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_turntable_files(make_renderer, tmp_path, suffix):
    r = make_renderer((40, 32))
    out = tmp_path / f"spin{suffix}"
    seen = []
    write_turntable(
        r,
        _synthetic(),
        out,
        6,
        tf=SYN_TF,
        slices=24,
        light_size=32,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert seen[-1] == (6, 6) and len(seen) == 6
    frames = (
        iio.imread(out, index=None)
        if suffix == ".gif"
        else np.stack(list(iio.imiter(out, plugin="FFMPEG")))
    )
    assert frames.shape[0] == 6 and frames.shape[1:3] == (32, 40)
    assert not list(tmp_path.glob(".mspp-*"))
    # the views differ: it turns
    assert np.abs(frames[0].astype(int) - frames[3].astype(int)).max() > 10


def test_turntable_bad_suffix(make_renderer, tmp_path):
    with pytest.raises(mspp.InputError, match=r"gif or \.mp4"):
        write_turntable(make_renderer((8, 8)), _synthetic(), tmp_path / "x.avi", 2)
