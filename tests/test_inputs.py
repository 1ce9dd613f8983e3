"""One set of defaults and what mspp.render takes: the API, the CLI and the notebook widget give
the same picture for the same call (the ``auto`` window everywhere); NumPy, dask and xarray
inputs, boolean masks and label arrays; the ``window=`` and ``spacing=`` keywords."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import mspp
from mspp import TransferFunction, Volume, as_volume
from mspp.cli import main
from mspp.errors import InputError
from mspp.gpu.upload import plan_upload

SETTINGS = mspp.RenderSettings(slices=48, light_size=64)
SIZE = (64, 56)


def _widget_screenshot(gl, data, **kw) -> np.ndarray | None:
    """What ``mspp.Viewer(data, **kw)`` shows (None without jupyter_rfb); the widget's own
    context is made and released, and the tests' made current again."""
    try:
        import jupyter_rfb  # noqa: F401
    except ImportError:
        return None
    v = mspp.Viewer(data, size=SIZE, settings=SETTINGS, overlays=(), **kw)
    try:
        return v.screenshot()
    finally:
        v.close()
        gl.__enter__()


def _blob(shape=(20, 24, 28)) -> np.ndarray:
    z, y, x = np.mgrid[0 : shape[0], 0 : shape[1], 0 : shape[2]].astype(np.float32)
    r2 = (x - 12) ** 2 + (y - 11) ** 2 + (z - 9) ** 2
    return (100 * np.exp(-r2 / 40)).astype(np.float32)


def test_api_cli_and_notebook_agree_on_the_defaults(tmp_path, gl, make_renderer, datasets):
    """``mspp.render(mspp.load('tooth.nrrd'), tf='ct-bone')`` is the CLI's picture: the auto
    window, not the data range (the foggy box of before)."""
    path = datasets / "tooth.nrrd"
    vol = mspp.load(path)
    assert vol.effective_window == vol.suggested_window() != vol.full_window
    # the widget and the CLI make (and release) their own contexts: before the test's renderer
    widget = _widget_screenshot(gl, vol, tf="ct-bone")
    out = tmp_path / "t.png"
    argv = ["render", str(path), "-o", str(out), "--tf", "ct-bone", "--size", "64x56"]
    assert main([*argv, "--slices", "48", "--light-size", "64"]) == 0
    gl.__enter__()
    r = make_renderer(SIZE, settings=SETTINGS)
    api = r.render(vol, tf="ct-bone")
    assert np.array_equal(np.asarray(Image.open(out)), api)
    full = r.render(vol, tf="ct-bone", window="full")
    assert np.array_equal(full, r.render(vol.with_window(vol.value_range), tf="ct-bone"))
    assert not np.array_equal(full, api)
    assert widget is None or np.array_equal(widget, api)


def test_window_keyword_and_an_imported_functions_range(make_renderer):
    a = _blob()
    r = make_renderer(SIZE, settings=SETTINGS)
    assert np.array_equal(r.render(a, window=(10, 90)), r.render(Volume(a, window=(10, 90))))
    assert np.array_equal(
        r.render(a, window="full"), r.render(Volume(a, window=(a.min(), a.max())))
    )
    assert Volume(a, window="full").window == Volume(a).full_window
    assert Volume(a, window="auto").window is None
    # a ParaView map's data range is the window unless one is given, as in the CLI
    tf = TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0), (1, 0.5)))
    ranged = TransferFunction(color=tf.color, opacity=tf.opacity, data_range=(20, 60))
    assert np.array_equal(r.render(a, tf=ranged), r.render(a, tf=tf, window=(20, 60)))
    assert np.array_equal(r.render(a, tf=ranged, window="full"), r.render(a, tf=tf, window="full"))


def test_numpy_arrays_masks_and_labels(make_renderer):
    a = _blob()
    r = make_renderer(SIZE, settings=SETTINGS)
    assert np.array_equal(r.render(a), r.render(Volume(a)))
    assert np.array_equal(
        r.render(a, spacing=(1, 1, 2.5)), r.render(Volume(a, spacing=(1, 1, 2.5)))
    )
    assert np.allclose(as_volume(a, (1, 1, 2.5)).extents, np.array([28, 24, 50]) / 50)
    mask = a > 50
    v = as_volume(mask)
    assert v.data.dtype == np.uint8 and set(np.unique(v.data)) == {0, 1}
    assert v.data.base is mask or np.shares_memory(v.data, mask)  # a view, not a copy
    assert v.effective_window[1] == 1.0 and v.effective_window[0] < 0.5
    up = plan_upload(v)  # two levels spread over the 8 bits, so filtering interpolates
    assert up.dtype == "f1" and set(np.unique(up.array)) == {0, 255} and up.texel_scale == 1
    assert np.array_equal(r.render(mask), r.render(mask.astype(np.uint8)))
    as_float = r.render(mask.astype(np.float32)).astype(int)  # a float texture: within 2/255
    assert np.abs(r.render(mask).astype(int) - as_float).max() <= 2
    labels = np.zeros(a.shape, np.int64)
    labels[mask] = 5
    labels[a > 80] = 9
    lv = as_volume(labels)
    assert lv.value_range == (0.0, 9.0) and np.array_equal(lv.data, labels)
    assert np.array_equal(
        r.render(labels, window=(0, 9)), r.render(labels.astype(np.float32), window=(0, 9))
    )


def test_dask_arrays(make_renderer):
    da = pytest.importorskip("dask.array")
    a = _blob()
    r = make_renderer(SIZE, settings=SETTINGS)
    lazy = da.from_array(a, chunks=(5, 8, 8)) * 1.0
    assert np.array_equal(r.render(lazy), r.render(a))
    assert np.array_equal(as_volume(lazy).data, a)


def test_xarray_dataarrays_give_their_spacing(make_renderer):
    xr = pytest.importorskip("xarray")
    a = _blob()
    nz, ny, nx = a.shape
    coords = {
        "x": 0.5 * np.arange(nx),
        "y": 2.0 * np.arange(ny),
        "z": 10.0 - 1.5 * np.arange(nz),  # decreasing: the axis is flipped
    }
    arr = xr.DataArray(a.transpose(2, 1, 0), dims=("x", "y", "z"), coords=coords, name="blob")
    v = as_volume(arr)
    assert v.spacing == (0.5, 2.0, 1.5) and v.name == "blob"
    assert np.array_equal(v.data, a[::-1])
    r = make_renderer(SIZE, settings=SETTINGS)
    assert np.array_equal(r.render(arr), r.render(Volume(a[::-1], spacing=(0.5, 2.0, 1.5))))
    assert as_volume(arr, spacing=(1, 1, 1)).spacing == (1.0, 1.0, 1.0)
    # other names: taken in their order as [z][y][x]; without coordinates, unit spacing
    plain = xr.DataArray(a, dims=("k", "j", "i"))
    assert as_volume(plain).spacing == (1.0, 1.0, 1.0)
    uneven = arr.assign_coords(x=np.r_[0.0, np.cumsum(1 + 0.1 * np.arange(nx - 1))])
    with pytest.raises(InputError, match="not evenly spaced"):
        as_volume(uneven)
    assert as_volume(uneven, spacing=(1, 2, 3)).spacing == (1.0, 2.0, 3.0)
    with pytest.raises(InputError, match="3-D"):
        as_volume(xr.DataArray(a[0], dims=("y", "x")))


def test_the_notebook_widget_takes_arrays(gl, make_renderer):
    pytest.importorskip("jupyter_rfb")
    a = _blob()
    widget = _widget_screenshot(gl, a, spacing=(1, 1, 2), tf="viridis")
    r = make_renderer(SIZE, settings=SETTINGS)
    assert np.array_equal(widget, r.render(a, spacing=(1, 1, 2), tf="viridis"))


def test_import_mspp_imports_neither_dask_nor_xarray():
    code = (
        "import sys, numpy as np, mspp\n"
        "v = mspp.as_volume(np.zeros((2, 3, 4), bool))\n"
        "assert 'dask' not in sys.modules and 'xarray' not in sys.modules, 'imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
