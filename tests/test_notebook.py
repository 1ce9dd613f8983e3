"""``mspp.Viewer``, the Jupyter widget: it renders the offscreen image of its scene and answers
simulated pointer events (jupyter_rfb's event dicts) by orbiting; in a notebook executed
headless (nbclient), ``display`` works before and after frames and leaves the frame as a PNG;
a bad argument is one InputError."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mspp

pytest.importorskip("jupyter_rfb", reason="the notebook extra: pip install 'mspp[notebook]'")


@pytest.fixture
def viewer(headsq):
    v = mspp.Viewer(
        headsq.with_window((0, 1500)),
        tf="ct-bone",
        size=(96, 80),
        settings=mspp.RenderSettings(slices=48, light_size=64),
        overlays=(),  # the tests compare the volume image
    )
    yield v
    v.close()


def test_screenshot_is_the_offscreen_render(viewer, headsq, make_renderer):
    image = viewer.screenshot()
    r = make_renderer((96, 80), settings=mspp.RenderSettings(slices=48, light_size=64))
    ref = r.render(headsq.with_window((0, 1500)), tf="ct-bone")
    assert image.shape == (80, 96, 4)
    assert np.array_equal(image, ref)
    assert np.array_equal(viewer.get_frame(), ref)  # what jupyter_rfb sends


def test_screenshot_at_a_size_and_transparent(viewer, headsq, make_renderer):
    image = viewer.screenshot(size=(40, 30), transparent=True)
    r = make_renderer((40, 30), settings=mspp.RenderSettings(slices=48, light_size=64))
    ref = r.render(headsq.with_window((0, 1500)), tf="ct-bone", transparent=True)
    assert image.shape == (30, 40, 4) and np.array_equal(image, ref)
    assert image[0, 0, 3] == 0 and image[..., 3].max() == 255
    assert np.all(viewer.get_frame()[..., 3] == 255)  # the widget shows the opaque frame


def test_drag_orbits_and_the_next_frame_differs(viewer):
    before = viewer.screenshot()
    az = viewer.state.camera.azimuth
    viewer.handle_event(
        {
            "event_type": "pointer_down",
            "x": 10,
            "y": 10,
            "button": 1,
            "buttons": [1],
            "modifiers": [],
        }
    )
    viewer.handle_event(
        {
            "event_type": "pointer_move",
            "x": 60,
            "y": 20,
            "button": 1,
            "buttons": [1],
            "modifiers": [],
        }
    )
    preview = viewer.get_frame()  # mid-drag: progressive quality
    assert viewer.renderer.stats.slices == viewer.state.preview_slices()
    viewer.handle_event(
        {"event_type": "pointer_up", "x": 60, "y": 20, "button": 1, "buttons": [], "modifiers": []}
    )
    assert viewer.state.camera.azimuth == pytest.approx((az - 50 * 0.4) % 360)
    after = viewer.screenshot()
    assert viewer.renderer.stats.slices == 48
    assert np.abs(after.astype(int) - before.astype(int)).max() > 30
    assert preview.shape == after.shape


def test_controls_change_the_scene(viewer):
    method, shadows, light_volume, translucency = viewer.controls.children
    light_volume.value = True
    viewer.screenshot()
    assert viewer.state.settings.light_volume and viewer.renderer.stats.light_volume_bytes > 0
    light_volume.value = False
    method.value = "half-angle"
    shadows.value = False
    translucency.value = 0.5
    s = viewer.state
    assert (s.settings.method, s.settings.shadows, s.illumination.translucency) == (
        "half-angle",
        False,
        0.5,
    )
    viewer.screenshot()
    assert viewer.renderer.stats.method == "half-angle" and not viewer.renderer.stats.shadows
    assert viewer.renderer.stats.light_volume_bytes == 0


def test_import_mspp_stays_light():
    code = (
        "import sys, mspp; heavy = [m for m in ('jupyter_rfb', 'ipywidgets', 'glfw',"
        " 'imgui_bundle') if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# -- in a notebook: executed headless by nbclient, its outputs read back -----------------------


def _png(output: dict) -> np.ndarray:
    import base64
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(base64.b64decode(output["data"]["image/png"]))))


def test_display_in_an_executed_notebook(tmp_path, make_renderer):
    """``display(v)`` before and after frames are drawn, a static PNG of the frame in each
    display's output (what a saved notebook keeps), and a bad argument one InputError with no
    second traceback (formerly Widget.__del__'s AttributeError)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from .test_render import _synthetic

    np.save(tmp_path / "vol.npy", _synthetic().data)
    settings = "mspp.RenderSettings(slices=24, light_size=32)"
    cells = [
        "import mspp\n"
        "vol = mspp.load('vol.npy')\n"
        f"v = mspp.Viewer(vol, tf='viridis', window=(0, 1), size=(64, 48), settings={settings},"
        " overlays='none')",
        "display(v)",  # no frame drawn yet
        "v.send_frame(v.get_frame())\nv.display()",  # as jupyter_rfb does once a frame is drawn
        "v.set('azimuth', 120)\ndisplay(v)",
        "mspp.Viewer(vol, tf='engin')",
        "import gc\ngc.collect()\nprint('collected')",
    ]
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    client = nbclient.NotebookClient(
        nb, timeout=300, allow_errors=True, resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [cell.outputs for cell in nb.cells]
    for k in (1, 2, 3):
        assert [o.output_type for o in outputs[k]] == ["display_data"], outputs[k]
        assert "application/vnd.jupyter.widget-view+json" in outputs[k][0]["data"]
    assert "text/html" in outputs[2][0]["data"]  # jupyter_rfb's snapshot, now it has a frame
    r = make_renderer((64, 48), settings=mspp.RenderSettings(slices=24, light_size=32))
    vol = mspp.load(tmp_path / "vol.npy")
    first = r.render(vol, tf="viridis", window=(0, 1))
    turned = r.render(vol, tf="viridis", window=(0, 1), camera=mspp.Camera(azimuth=120))
    assert np.array_equal(_png(outputs[1][0]), first)
    assert np.array_equal(_png(outputs[2][0]), first)
    assert np.array_equal(_png(outputs[3][0]), turned)
    errors = [o for o in outputs[4] if o.output_type == "error"]
    assert len(errors) == 1 and errors[0]["ename"] == "InputError"
    assert "unknown transfer function preset 'engin'" in errors[0]["evalue"]
    later = [o for cell in outputs[4:] for o in cell if o.output_type == "stream"]
    assert [o["text"] for o in later] == ["collected\n"]  # nothing from Widget.__del__


def test_a_bad_argument_is_one_error_without_a_second_traceback():
    code = (
        "import gc, numpy as np, mspp\n"
        "try:\n"
        "    mspp.Viewer(np.zeros((4, 4, 4), np.float32), tf='engin')\n"
        "except mspp.InputError as exc:\n"
        "    print('InputError:', exc)\n"
        "for bad in ({'size': (0, 5)}, {'window': (5, 1)}):\n"
        "    try:\n"
        "        mspp.Viewer(np.zeros((4, 4, 4), np.float32), **bad)\n"
        "    except mspp.InputError as exc:\n"
        "        print('InputError:', exc)\n"
        "gc.collect()\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("InputError:") == 3, p.stdout
    assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr, p.stderr
