"""``mspp.Viewer``, the Jupyter widget: it renders the offscreen image of its scene and answers
simulated pointer events (jupyter_rfb's event dicts) by orbiting."""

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
    )
    yield v
    v.close()


def test_snapshot_is_the_offscreen_render(viewer, headsq, make_renderer):
    image = viewer.snapshot()
    r = make_renderer((96, 80), settings=mspp.RenderSettings(slices=48, light_size=64))
    ref = r.render(headsq.with_window((0, 1500)), tf="ct-bone")
    assert image.shape == (80, 96, 4)
    assert np.array_equal(image, ref)
    assert np.array_equal(viewer.get_frame(), ref)  # what jupyter_rfb sends


def test_drag_orbits_and_the_next_frame_differs(viewer):
    before = viewer.snapshot()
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
    after = viewer.snapshot()
    assert viewer.renderer.stats.slices == 48
    assert np.abs(after.astype(int) - before.astype(int)).max() > 30
    assert preview.shape == after.shape


def test_controls_change_the_scene(viewer):
    method, shadows, translucency = viewer.controls.children
    method.value = "half-angle"
    shadows.value = False
    translucency.value = 0.5
    s = viewer.state
    assert (s.settings.method, s.settings.shadows, s.illumination.translucency) == (
        "half-angle",
        False,
        0.5,
    )
    viewer.snapshot()
    assert viewer.renderer.stats.method == "half-angle" and not viewer.renderer.stats.shadows


def test_import_mspp_stays_light():
    code = (
        "import sys, mspp; heavy = [m for m in ('jupyter_rfb', 'ipywidgets', 'glfw',"
        " 'imgui_bundle') if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
