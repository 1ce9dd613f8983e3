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


def test_orbit_elevation_sweep_closes_the_loop():
    cams = orbit(mspp.Camera(azimuth=0, elevation=10), 8, elevation_sweep=30)
    assert [c.elevation for c in cams] == pytest.approx(
        [10 + 30 * np.sin(2 * np.pi * k / 8) for k in range(8)]
    )
    assert cams[2].elevation == pytest.approx(40) and cams[6].elevation == pytest.approx(-20)
    with pytest.raises(mspp.InputError, match="elevation sweep"):
        orbit(mspp.Camera(), 4, elevation_sweep=90)


def test_turntable_fps_and_sweep_from_the_cli(tmp_path, gl):
    from PIL import Image

    from mspp.cli import main

    src = tmp_path / "vol.npy"
    np.save(src, _synthetic().data)
    common = ["--size", "32x24", "--slices", "16", "--light-size", "32", "--turntable", "5"]
    gif, mp4 = tmp_path / "spin.gif", tmp_path / "spin.mp4"
    assert main(["render", str(src), "-o", str(gif), *common, "--fps", "10"]) == 0
    with Image.open(gif) as im:
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    assert durations == [100] * 5  # 10 frames per second
    sweep = ["--fps", "12.5", "--elevation-sweep", "40", "--elevation", "0"]
    assert main(["render", str(src), "-o", str(mp4), *common, *sweep]) == 0
    assert iio.immeta(mp4, plugin="FFMPEG")["fps"] == pytest.approx(12.5)
    frames = np.stack(list(iio.imiter(mp4, plugin="FFMPEG")))
    assert frames.shape[:3] == (5, 24, 32)
    flat = tmp_path / "flat.mp4"
    assert main(["render", str(src), "-o", str(flat), *common, "--elevation", "0"]) == 0
    assert iio.immeta(flat, plugin="FFMPEG")["fps"] == pytest.approx(24)  # the default
    level = np.stack(list(iio.imiter(flat, plugin="FFMPEG"))).astype(int)
    # frame 0 is at elevation 0 in both; frame 1 is lifted by the sweep
    assert np.abs(level[0] - frames[0]).max() <= 6
    assert np.abs(level[1] - frames[1]).max() > 20
