"""matplotlib colour-map names as transfer functions: the built-in maps equal matplotlib's
entries, the opacity is a linear ramp, the names work in the API, the CLI and the viewer, and
without matplotlib the built-in names still work (the same functions) while the others say
what to install."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import mspp
from mspp import TransferFunction, colormaps
from mspp.cli import main
from mspp.errors import InputError
from mspp.scene import linear_to_srgb


def _lut_srgb(tf: TransferFunction) -> np.ndarray:
    lut = tf.lut()
    return linear_to_srgb(lut[:, :3])


@pytest.mark.parametrize("name", ["viridis", "plasma", "inferno", "magma"])
def test_builtin_maps_equal_matplotlibs(name):
    mpl = pytest.importorskip("matplotlib")
    entries = mpl.colormaps[name](np.arange(256))[:, :3]
    assert np.abs(colormaps._builtin(name) - entries).max() <= 0.5 / 65535 + 1e-9
    # the function's 256-entry table: within half an 8-bit step of every entry
    assert np.abs(_lut_srgb(TransferFunction.preset(name)) - entries).max() <= 0.5 / 255 + 1e-6


def test_opacity_is_a_linear_ramp_and_names_reverse():
    tf = TransferFunction.preset("viridis")
    s = np.linspace(0, 1, 256)
    assert np.allclose(tf.lut()[:, 3], colormaps.RAMP[1][1] * s, atol=1e-7)
    assert tf.name == "viridis" and len(tf.color) < 40  # simplified, editable
    gray = TransferFunction.preset("gray")
    assert gray.color == ((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0))
    assert TransferFunction.preset("grey") == TransferFunction(
        color=gray.color, opacity=gray.opacity, name="grey"
    )
    rev = _lut_srgb(TransferFunction.preset("magma_r"))
    assert np.abs(rev - _lut_srgb(TransferFunction.preset("magma"))[::-1]).max() <= 1 / 255


def test_simplify_keeps_the_line_within_tolerance(rng):
    rgb = np.cumsum(rng.random((256, 3)), axis=0)
    rgb /= rgb.max(axis=0)
    pts = np.array(colormaps.simplify(rgb, tol=0.01))
    s = np.linspace(0, 1, 256)
    back = np.stack([np.interp(s, pts[:, 0], pts[:, k]) for k in (1, 2, 3)], axis=1)
    assert np.abs(back - rgb).max() <= 0.01 + 1e-12
    assert pts[0, 0] == 0.0 and pts[-1, 0] == 1.0


def test_other_matplotlib_names_with_matplotlib():
    mpl = pytest.importorskip("matplotlib")
    entries = mpl.colormaps["cividis"](np.linspace(0, 1, 256))[:, :3]
    assert np.abs(_lut_srgb(TransferFunction.preset("cividis")) - entries).max() <= 1 / 255


def test_without_matplotlib(monkeypatch):
    """Built-in names give the same functions; other names say what to install."""
    with_mpl = TransferFunction.preset("magma")
    colormaps.points.cache_clear()
    monkeypatch.setattr(colormaps, "_matplotlib", lambda name: None)
    monkeypatch.setattr(colormaps, "have_matplotlib", lambda: False)
    try:
        assert TransferFunction.preset("magma") == with_mpl
        with pytest.raises(InputError, match=r'pip install "mspp\[plot\]"'):
            TransferFunction.preset("cividis")
    finally:
        colormaps.points.cache_clear()


def test_names_in_the_api_the_cli_and_the_viewer(tmp_path, gl, make_renderer):
    from mspp.viewer.state import ViewerState, set_value

    a = np.zeros((20, 24, 28), np.float32)
    a[4:16, 6:18, 8:20] = np.linspace(0.2, 1.0, 12)[None, None, :]
    np.save(tmp_path / "v.npy", a)
    out = tmp_path / "v.png"
    argv = ["render", str(tmp_path / "v.npy"), "-o", str(out), "--size", "48x40"]
    assert main([*argv, "--slices", "32", "--tf", "viridis", "--window", "0,1"]) == 0
    cli = np.asarray(Image.open(out))
    vol = mspp.Volume(a, window=(0, 1))
    api = make_renderer((48, 40)).render(vol, tf="viridis", slices=32)
    assert np.array_equal(cli, api)
    assert cli[..., 1].max() > cli[..., 0].max()  # viridis' yellow-green, not grey
    state = ViewerState(
        frames=[mspp.Volume(a)],
        tf=TransferFunction.preset("grayscale"),
        camera=mspp.Camera(),
        light=mspp.DirectionalLight(),
        illumination=mspp.Illumination(),
        settings=mspp.RenderSettings(),
    )
    set_value(state, "tf", "inferno")
    assert state.tf == TransferFunction.preset("inferno")
