"""``mspp view``'s layout, frame rates, screenshots and panel state: the panel docked beside the
view (never over it, from a screenshot of the window), collapsed and hidden; rendered frames
counted by kind (idle frames not); screenshots at any size and with a transparent background
equal to the offscreen render; the preset boxes show the preset chosen; the slices per pass
disabled where a method draws one slice per pass. The layout arithmetic without a window."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from mspp.viewer.layout import (
    COLLAPSED_WIDTH,
    MIN_WINDOW_HEIGHT,
    PANEL_MIN,
    PANEL_WIDTH,
    default_window,
    layout,
)

from .test_viewer import SCENE, diff, headsq_state, offscreen, run_view


def overlaps(a, b) -> bool:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    return ax < bx + bw and bx < ax + aw and ay < by + bh and by < ay + ah


def test_layout_arithmetic():
    assert default_window((512, 512)) == (512 + PANEL_WIDTH, 512)
    assert default_window((160, 120)) == (160 + PANEL_WIDTH, MIN_WINDOW_HEIGHT)
    lay = layout(default_window((512, 512)), (512, 512))
    assert lay.view == (0, 0, 512, 512) and lay.panel == (512, 0, PANEL_WIDTH, 512)
    # a small view keeps its size, centred in the column beside the panel
    lay = layout(default_window((160, 120)), (160, 120))
    assert lay.view == (0, (MIN_WINDOW_HEIGHT - 120) // 2, 160, 120)
    # resized, collapsed or hidden: the largest rectangle of the aspect in what is left
    lay = layout((1200, 800), (512, 512), collapsed=True)
    assert lay.panel == (1200 - COLLAPSED_WIDTH, 0, COLLAPSED_WIDTH, 800)
    assert lay.view == ((1200 - COLLAPSED_WIDTH - 800) // 2, 0, 800, 800)
    assert layout((1000, 500), (400, 200), show_panel=False).view == (0, 0, 1000, 500)
    assert layout((1000, 600), (400, 200), width=10).panel[2] == PANEL_MIN  # clamped
    for window, size in [((300, 300), (512, 512)), ((2000, 90), (64, 640)), ((401, 50), (9, 9))]:
        lay = layout(window, size)
        assert not overlaps(lay.view, lay.panel) and min(lay.view[2:]) >= 1
        assert lay.view[0] + lay.view[2] <= lay.panel[0]


def test_panel_beside_the_view_collapsed_and_hidden(xvfb, tmp_path, datasets, make_renderer):
    engine = datasets / "engine.nrrd"
    events = [
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "window.png", "what": "window"},
        {"type": "screenshot", "path": "view.png"},
        {"type": "stats", "path": "open.json"},
        {"type": "set", "name": "panel_collapsed", "value": True},
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "collapsed.png", "what": "window"},
        {"type": "stats", "path": "collapsed.json"},
        {"type": "key", "key": "TAB"},
        {"type": "wait", "frames": 1},
        {"type": "stats", "path": "hidden.json"},
        {"type": "key", "key": "TAB"},
        {"type": "set", "name": "panel_collapsed", "value": False},
        {"type": "set", "name": "panel_width", "value": 360},
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "narrow.png", "what": "window"},
        {"type": "stats", "path": "narrow.json"},
    ]
    p = run_view(xvfb, [engine, *SCENE], events, tmp_path)
    assert p.returncode == 0, p.stderr
    stats = {k: json.loads((tmp_path / f"{k}.json").read_text())["layout"]
             for k in ("open", "collapsed", "hidden", "narrow")}  # fmt: skip
    window = default_window((160, 120))
    assert stats["open"]["window"] == list(window)
    assert stats["open"]["view"][2:] == [160, 120]  # the requested size
    assert stats["open"]["panel"] == [160, 0, PANEL_WIDTH, window[1]]
    assert stats["collapsed"]["panel"][2] == COLLAPSED_WIDTH
    assert stats["hidden"]["panel"] is None
    assert stats["hidden"]["view"] == [0, (window[1] - 420) // 2, 560, 420]
    assert stats["narrow"]["panel"][2] == 360
    view = np.asarray(Image.open(tmp_path / "view.png"))
    assert diff(view, offscreen(make_renderer, [engine, *SCENE])) <= 1
    h, w = view.shape[:2]
    centre = view[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3].astype(int)
    assert (np.abs(centre - 26).max(axis=2) > 30).mean() > 0.3  # the volume, not background
    # around the view and left of the panel: the margin colour (the view is centred below it)
    margin = np.asarray(Image.open(tmp_path / "window.png"))[0, 0].astype(int)
    pytest.importorskip("imgui_bundle", reason="the viewer extra: pip install 'mspp[viewer]'")
    from mspp.viewer.app import MARGIN_COLOUR

    assert np.abs(margin - 255 * np.asarray(MARGIN_COLOUR)).max() <= 1
    for name in ("open", "collapsed", "narrow"):
        lay = stats[name]
        assert not overlaps(lay["view"], lay["panel"])
        shot = np.asarray(Image.open(tmp_path / f"{'window' if name == 'open' else name}.png"))
        assert shot.shape[:2] == (window[1], window[0])
        vx, vy, vw, vh = lay["view"]
        px, py, pw, _ = lay["panel"]
        inside = shot[vy : vy + vh, vx : vx + vw]
        if name == "open":  # no panel pixel over the view: it is the view's own image
            assert np.array_equal(inside, view)
        outside = np.ones(shot.shape[:2], bool)
        outside[vy : vy + vh, vx : vx + vw] = False
        outside[:, px:] = False
        assert np.all(shot[outside] == margin), name
        # the panel draws its rectangle (title bar, widgets): not the margin there
        title = shot[py : py + 18, px : px + pw]
        assert (title != margin).any(axis=2).mean() > 0.9, name
    wide = np.asarray(Image.open(tmp_path / "collapsed.png"))
    vx, vy, vw, vh = stats["collapsed"]["view"]
    assert (vw, vh) == (window[0] - COLLAPSED_WIDTH, (window[0] - COLLAPSED_WIDTH) * 3 // 4)
    ref = offscreen(make_renderer, [engine, *SCENE], size=(vw, vh))
    assert diff(wide[vy : vy + vh, vx : vx + vw], ref) <= 1  # rendered at the new size


def test_rendered_frames_counted_by_kind_and_screenshots_at_any_size(
    xvfb, tmp_path, datasets, make_renderer
):
    engine = datasets / "engine.nrrd"
    events = [
        {"type": "wait", "frames": 6},  # one still frame, then idle frames: none rendered
        {"type": "stats", "path": "idle.json"},
        {"type": "drag", "from": [40, 40], "to": [70, 40], "steps": 3},
        {"type": "wait", "frames": 4},
        {"type": "stats", "path": "dragged.json"},
        {"type": "key", "key": "R"},
        {"type": "screenshot", "path": "big.png", "size": [240, 100]},
        {"type": "key", "key": "S"},  # at --screenshot-size
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "view.png"},
        {"type": "screenshot", "path": "window.png", "what": "window"},
        {"type": "stats", "path": "end.json"},
    ]
    args = [engine, *SCENE, "--screenshot-size", "64x96", "--transparent"]
    p = run_view(xvfb, args, events, tmp_path)
    assert p.returncode == 0, p.stderr
    idle, dragged, end = (json.loads((tmp_path / f"{k}.json").read_text())
                          for k in ("idle", "dragged", "end"))  # fmt: skip
    assert idle["rendered"] == {"interaction": 0, "still": 1} and idle["frames_drawn"] == 6
    # three preview frames while the drag moved, one still frame after it
    assert dragged["rendered"] == {"interaction": 3, "still": 2}
    # the frames drawn meanwhile: the stats event's, the drag's 3 moves and release, 4 waits
    assert dragged["frames_drawn"] - idle["frames_drawn"] == 1 + 4 + 4
    transparent = [engine, *SCENE, "--transparent"]
    big = np.asarray(Image.open(tmp_path / "big.png"))
    assert big.shape == (100, 240, 4)  # RGBA: the background left out
    ref = offscreen(make_renderer, transparent, size=(240, 100), rgba=True)
    assert diff(big, ref) == 0 and big[0, 0, 3] == 0 and big[..., 3].max() > 100
    key = np.asarray(Image.open(tmp_path / "mspp-view-000.png"))
    assert diff(key, offscreen(make_renderer, transparent, size=(64, 96), rgba=True)) == 0
    view = np.asarray(Image.open(tmp_path / "view.png"))
    assert view.shape == (120, 160, 4)
    assert diff(view, offscreen(make_renderer, transparent, rgba=True)) == 0
    # while the window shows the opaque image, rendered again at the view's size
    vx, vy, vw, vh = end["layout"]["view"]
    shown = np.asarray(Image.open(tmp_path / "window.png"))[vy : vy + vh, vx : vx + vw]
    assert diff(shown, offscreen(make_renderer, [engine, *SCENE])) <= 1
    assert end["last"]["size"] == [160, 120]


# -- the panel without a window ------------------------------------------------------------------


def _panel(state, method_targets=6):
    pytest.importorskip("imgui_bundle", reason="the viewer extra: pip install 'mspp[viewer]'")
    from mspp.viewer.panel import Panel

    stats = SimpleNamespace(slices=64, slices_per_pass=4, light_size=128)
    renderer = SimpleNamespace(max_targets=method_targets, stats=stats)
    return Panel(SimpleNamespace(state=state, renderer=renderer))


def test_preset_boxes_show_the_preset_chosen(headsq):
    from mspp.viewer import tfeditor
    from mspp.viewer.state import set_value

    st = headsq_state(headsq)
    p = _panel(st)
    assert p.tf_preset() == "ct-bone" and p.window_preset() is None
    set_value(st, "tf", "viridis")
    set_value(st, "window", "full")
    assert p.tf_preset() == "viridis" and p.window_preset() == "full"
    set_value(st, "tf", tfeditor.add_opacity(st.tf, 0.5, 0.7))  # edited: no preset
    set_value(st, "window", (1.0, 900.0))
    assert p.tf_preset() is None and p.window_preset() is None


def test_pointer_widens_and_collapses_the_panel_and_orbits_the_view(xvfb, tmp_path, datasets):
    """Pointer events as glfw delivers them (through imgui's backend): the panel's left edge
    dragged 100 pixels left widens it by 100 and the view refits; its arrow collapses it; a
    drag over the view orbits."""
    window = default_window((160, 120))
    edge = window[0] - PANEL_WIDTH  # the panel's left edge
    events = [
        {"type": "wait", "frames": 1},
        {"type": "pointer", "from": [edge + 1, 300], "to": [edge - 99, 300], "button": "left"},
        {"type": "wait", "frames": 2},
        {"type": "stats", "path": "wide.json"},
        {"type": "pointer", "from": [30, 240], "to": [80, 240], "button": "left"},
        {"type": "stats", "path": "orbit.json"},
        {"type": "pointer", "from": [edge - 88, 9], "to": [edge - 88, 9], "button": "left"},
        {"type": "wait", "frames": 2},
        {"type": "stats", "path": "collapsed.json"},
    ]
    args = [datasets / "engine.nrrd", *SCENE]
    p = run_view(xvfb, args, events, tmp_path)
    assert p.returncode == 0, p.stderr
    wide, orbit, collapsed = (json.loads((tmp_path / f"{k}.json").read_text())
                              for k in ("wide", "orbit", "collapsed"))  # fmt: skip
    assert wide["layout"]["panel"] == [edge - 100, 0, PANEL_WIDTH + 100, window[1]]
    vw, vh = wide["layout"]["view"][2:]
    assert (vw, vh) == (edge - 100, (edge - 100) * 3 // 4)  # the aspect kept
    assert wide["camera"]["azimuth"] == 30  # the edge drag turned nothing
    # the resize drew previews, then one still frame at the size reached
    assert wide["rendered"]["interaction"] >= 1 and wide["last"]["size"] == [vw, vh]
    assert orbit["camera"]["azimuth"] == pytest.approx(30 - 50 * 0.4)
    assert collapsed["layout"]["panel"][2] == COLLAPSED_WIDTH
