"""``mspp view`` under Xvfb: scripted sessions against the offscreen render, 500 frames with
flat GL object counts and memory, a time series, bad input; and the pure parts of the viewer
(mouse arithmetic, transfer-function edits, state setters) without a window.

The window tests start their own Xvfb (the ``xvfb`` fixture of conftest.py; Debian package
``xvfb``, which ``./do`` installs) on a free display and skip, saying why, only when it cannot
be started.
"""

from __future__ import annotations

from dataclasses import replace

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from mspp.cli import build_parser
from mspp.options import scene_from_args
from mspp.methods import METHODS
from mspp.scene import Camera, DirectionalLight, RenderSettings, TransferFunction
from mspp.viewer import controls, tfeditor
from mspp.viewer.layout import PANEL_WIDTH
from mspp.viewer.state import ViewerState, set_value

# The window shows the renderer's own 8-bit target, copied by texelFetch: measured 0/255 on
# llvmpipe (GLX under Xvfb against EGL). The bound leaves room for a GPU driver's rounding.
WINDOW_TOLERANCE = 1


def run_view(env, args, events, tmp_path, timeout=240) -> subprocess.CompletedProcess:
    script = tmp_path / "events.json"
    script.write_text(json.dumps(events))
    cmd = [sys.executable, "-m", "mspp.cli", "view", *map(str, args), "--script", str(script)]
    return subprocess.run(
        cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=tmp_path
    )


def offscreen(make_renderer, argv, camera=None, volume=None, size=None, rgba=False):
    """The offscreen (EGL) render of the scene ``mspp render`` builds from ``argv`` (RGB, or
    with ``rgba`` RGBA)."""
    args = build_parser().parse_args(["render", *map(str, argv), "-o", "unused.png"])
    from mspp.options import load_from_args

    vol = load_from_args(args)
    scene = scene_from_args(args, vol)
    if volume is not None:
        scene.volume = volume.with_window(scene.volume.effective_window)
    r = make_renderer(size or scene.size, settings=scene.settings)
    kw = scene.render_kwargs()
    if camera is not None:
        kw["camera"] = camera(scene.camera)
    image = r.render(scene.volume, **kw)
    return image if rgba else image[..., :3]


def diff(a: np.ndarray, b: np.ndarray) -> int:
    assert a.shape == b.shape
    return int(np.abs(a.astype(int) - b.astype(int)).max())


SCENE = ["--tf", "engine", "--slices", "64", "--size", "160x120", "--light-size", "128"]
SCENE += ["--overlay", "none"]  # the window is compared with the offscreen volume image


def test_window_matches_offscreen(xvfb, tmp_path, datasets, make_renderer):
    engine = datasets / "engine.nrrd"
    events = [
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "start.png"},
        {"type": "drag", "from": [40, 40], "to": [100, 55], "steps": 3},
        {"type": "screenshot", "path": "orbit.png"},
        {"type": "set", "name": "method", "value": "half-angle"},
        {"type": "set", "name": "tf", "value": "ct-bone"},
        {"type": "set", "name": "translucency", "value": 0.5},
        # the panel keeps its width: the view beside it is 200 x 150 (the aspect kept)
        {"type": "resize", "size": [200 + PANEL_WIDTH, 150]},
        {"type": "wait", "frames": 3},
        {"type": "screenshot", "path": "edited.png"},
        {"type": "key", "key": "R"},
        {"type": "screenshot", "path": "reset.png"},
        {"type": "key", "key": "H"},
        {"type": "screenshot", "path": "panel.png", "what": "window"},
        {"type": "stats", "path": "stats.json"},
    ]
    p = run_view(xvfb, [engine, *SCENE], events, tmp_path)
    assert p.returncode == 0, p.stderr
    shot = {k: np.asarray(Image.open(tmp_path / f"{k}.png")) for k in
            ("start", "orbit", "edited", "reset", "panel")}  # fmt: skip

    def dragged(cam: Camera) -> Camera:
        for _ in range(3):  # the script's three moves of (20, 5) pixels
            cam = controls.orbit(cam, 20.0, 5.0)
        return cam

    base = [engine, *SCENE]
    assert diff(shot["start"], offscreen(make_renderer, base)) <= WINDOW_TOLERANCE
    assert diff(shot["orbit"], offscreen(make_renderer, base, dragged)) <= WINDOW_TOLERANCE
    assert diff(shot["start"], shot["orbit"]) > 30  # the drag turned the volume
    edited = [*base, "--method", "half-angle", "--tf", "ct-bone", "--translucency", "0.5"]
    ref = offscreen(make_renderer, edited, dragged, size=(200, 150))
    assert shot["edited"].shape == (150, 200, 3)
    assert diff(shot["edited"], ref) <= WINDOW_TOLERANCE
    ref = offscreen(make_renderer, edited, size=(200, 150))
    assert diff(shot["reset"], ref) <= WINDOW_TOLERANCE
    # the window: the help overlay over the view, the panel beside it
    assert shot["panel"].shape == (150, 200 + PANEL_WIDTH, 3)
    assert diff(shot["panel"][:, :200], shot["reset"]) > 50
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["last"]["method"] == "half-angle"
    assert stats["last"]["passes"] == 3 * 64 + 1  # eye, light, blur (translucency) + resolve
    assert stats["last"]["size"] == [200, 150]


def test_crop_box_widget_and_clip_planes(xvfb, tmp_path, datasets, make_renderer):
    """A left drag on the crop box widget's handle of the +x face moves that face by the part of
    the motion along the x axis on the screen (cropbox.drag_face); the window then shows the
    offscreen render of that crop, and of a clip plane set as the panel sets it."""
    from mspp import load
    from mspp.scene import FULL_BOX
    from mspp.viewer import cropbox

    engine = datasets / "engine.nrrd"
    size = (160, 120)
    camera, extents = Camera(), load(engine).extents  # the viewer's camera: the default
    handles, front = cropbox.handles(FULL_BOX, camera, extents, size)
    x, y = handles[1]  # the +x face
    assert front[1] and 0 < x < size[0] and 0 < y < size[1]
    events = [
        {"type": "key", "key": "B"},  # the widget
        {"type": "drag", "from": [x, y], "to": [x - 36, y + 6], "steps": 3},
        {"type": "screenshot", "path": "cropped.png"},
        {"type": "screenshot", "path": "widget.png", "what": "window"},
        {"type": "stats", "path": "cropped.json"},
        {"type": "set", "name": "clip", "value": [[0, 1, 0.5, 0.05]]},
        {"type": "key", "key": "B"},
        {"type": "screenshot", "path": "clipped.png"},
        {"type": "stats", "path": "clipped.json"},
    ]
    p = run_view(xvfb, [engine, *SCENE], events, tmp_path)
    assert p.returncode == 0, p.stderr
    crop = FULL_BOX
    for _ in range(3):  # the script's three moves of (-12, 2) pixels
        crop = cropbox.drag_face(crop, 1, -12.0, 2.0, camera, extents, size)
    assert 0.5 < crop[1] < 0.9 and crop[0] == 0 and crop[2:] == FULL_BOX[2:]
    stats = json.loads((tmp_path / "cropped.json").read_text())
    assert np.allclose(stats["crop"], crop)
    assert stats["camera"]["azimuth"] == camera.azimuth  # the drag did not orbit
    assert json.loads((tmp_path / "clipped.json").read_text())["clip_planes"] == [[0, 1, 0.5, 0.05]]
    shot = {k: np.asarray(Image.open(tmp_path / f"{k}.png")) for k in ("cropped", "clipped")}
    crop_arg = ["--crop", ",".join(map(repr, crop))]
    ref = offscreen(make_renderer, [engine, *SCENE, *crop_arg])
    assert diff(shot["cropped"], ref) <= WINDOW_TOLERANCE
    assert diff(shot["cropped"], offscreen(make_renderer, [engine, *SCENE])) > 30
    ref = offscreen(make_renderer, [engine, *SCENE, *crop_arg, "--clip", "0,1,0.5,0.05"])
    assert diff(shot["clipped"], ref) <= WINDOW_TOLERANCE
    vx, vy, vw, vh = stats["layout"]["view"]
    widget = np.asarray(Image.open(tmp_path / "widget.png"))[vy : vy + vh, vx : vx + vw]
    assert diff(widget, shot["cropped"]) > 50  # the box and its handles drawn over it


def test_crop_box_arithmetic():
    from mspp.scene import FULL_BOX
    from mspp.viewer import cropbox

    cam, ext, size = Camera(azimuth=0, elevation=0), np.array([1.0, 0.5, 0.5]), (200, 100)
    px, front = cropbox.handles(FULL_BOX, cam, ext, size)
    assert front.all()
    # looking down -z with x right and y up: the x faces left and right, +y at the top
    assert px[0, 0] < 100 < px[1, 0] and px[3, 1] < 50 < px[2, 1]
    assert np.allclose(px[[0, 1], 1], 50) and np.allclose(px[[2, 3], 0], 100)
    assert cropbox.pick(FULL_BOX, cam, ext, size, *px[1] + 3) == 1
    assert cropbox.pick(FULL_BOX, cam, ext, size, 100, 50) in (4, 5)  # the z faces, centred
    assert cropbox.pick(FULL_BOX, cam, ext, size, 2, 2) is None
    # dragging the +x handle half-way to the -x one halves the box along x
    half = (px[0, 0] - px[1, 0]) / 2
    crop = cropbox.drag_face(FULL_BOX, 1, half, 0.0, cam, ext, size)
    assert crop[1] == pytest.approx(0.5, abs=0.02) and crop[0] == 0 and crop[2:] == FULL_BOX[2:]
    # motion across the axis moves nothing; a face stops at the box and short of the other
    assert cropbox.drag_face(FULL_BOX, 1, 0.0, 30.0, cam, ext, size) == FULL_BOX
    assert cropbox.drag_face(FULL_BOX, 1, 500.0, 0.0, cam, ext, size)[1] == 1.0
    stop = cropbox.drag_face(FULL_BOX, 0, 500.0, 0.0, cam, ext, size)[0]
    assert stop == pytest.approx(1 - cropbox.MIN_SIZE)
    assert cropbox.edges(FULL_BOX, cam, ext, size).shape == (12, 2, 2)


def test_500_frames_leave_gl_objects_and_memory_flat(xvfb, tmp_path, datasets):
    events = [
        {"type": "drag", "from": [10, 10], "to": [60, 20], "steps": 20},
        {"type": "set", "name": "shadows", "value": False},
        {"type": "set", "name": "shadows", "value": True},
        # the renderer keeps the last two frames' buffers (a preview's and a still's): end
        # on a drag here too, so that both counts hold the same two kinds of frame
        {"type": "drag", "from": [10, 10], "to": [20, 10], "steps": 5},
        {"type": "wait", "frames": 5},
        {"type": "stats", "path": "before.json"},
        {"type": "drag", "from": [10, 10], "to": [400, 60], "steps": 320},
        {"type": "drag", "from": [10, 10], "to": [40, 40], "steps": 120, "mods": ["shift"]},
        {"type": "drag", "from": [50, 50], "to": [60, 70], "steps": 100, "button": "right"},
        {"type": "scroll", "steps": 2},
        {"type": "wait", "frames": 40},
        {"type": "stats", "path": "after.json"},
    ]
    args = [datasets / "engine.nrrd", "--tf", "engine", "--slices", "32", "--size", "96x96",
            "--light-size", "64"]  # fmt: skip
    p = run_view(xvfb, args, events, tmp_path)
    assert p.returncode == 0, p.stderr
    before = json.loads((tmp_path / "before.json").read_text())
    after = json.loads((tmp_path / "after.json").read_text())
    assert after["frames_drawn"] - before["frames_drawn"] >= 500
    assert after["renders"] - before["renders"] >= 500  # each drag step is a new frame
    assert after["gl_objects"] == before["gl_objects"]
    assert after["viewer_gl_objects"] == before["viewer_gl_objects"]
    assert after["rss_bytes"] - before["rss_bytes"] < 24 * 2**20


def test_time_series_steps_frames_in_place(xvfb, tmp_path, make_renderer, rng):
    from mspp import load

    folder = tmp_path / "series"
    folder.mkdir()
    base = rng.random((24, 24, 24)).astype(np.float32)
    for k in range(3):  # a blob moving along x
        z, y, x = np.mgrid[:24, :24, :24]
        blob = np.exp(-((x - 6 - 6 * k) ** 2 + (y - 12) ** 2 + (z - 12) ** 2) / 20.0)
        np.save(folder / f"t{k:02d}.npy", (blob + 0.05 * base).astype(np.float32))
    events = [
        {"type": "screenshot", "path": "f0.png"},
        {"type": "key", "key": "RIGHT"},
        {"type": "screenshot", "path": "f1.png"},
        {"type": "set", "name": "frame", "value": 2},
        {"type": "screenshot", "path": "f2.png"},
        {"type": "stats", "path": "stats.json"},
        {"type": "set", "name": "frame", "value": 0},
        {"type": "set", "name": "play_rate", "value": 30},
        {"type": "set", "name": "playing", "value": True},
        {"type": "wait", "frames": 3},
        {"type": "stats", "path": "playing.json"},
        {"type": "set", "name": "playing", "value": False},
        {"type": "stats", "path": "played.json"},
        {"type": "screenshot", "path": "paused.png"},
        {"type": "set", "name": "play_rate", "value": 120},
        {"type": "set", "name": "playing", "value": True},
        {"type": "wait", "frames": 3},
        {"type": "stats", "path": "fast.json"},
        {"type": "screenshot", "path": "playing.png"},
        {"type": "screenshot", "path": "window.png", "what": "window"},
    ]
    scene = ["--window", "0,1", "--slices", "48", "--size", "80x80", "--light-size", "64"]
    scene += ["--overlay", "none"]
    p = run_view(xvfb, [folder, *scene], events, tmp_path)
    assert p.returncode == 0, p.stderr
    shots = [np.asarray(Image.open(tmp_path / f"f{k}.png")) for k in range(3)]
    refs = []
    for k in range(3):
        vol = load(folder / f"t{k:02d}.npy")
        refs.append(offscreen(make_renderer, [folder / "t00.npy", *scene], volume=vol))
        assert diff(shots[k], refs[k]) <= WINDOW_TOLERANCE
    assert diff(shots[0], shots[1]) > 20
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["frame"] == 2
    # the frames written into one volume texture (and the default method's occupancy grid)
    assert stats["gl_objects"]["Texture3D"] == 1 + METHODS[RenderSettings().method].uses_occupancy
    # set playing (1 step), 3 waits (3 steps), stats (1), set paused: 5 steps from frame 0 of
    # 3; while playing the rate chosen and the steps per second measured are told
    assert json.loads((tmp_path / "played.json").read_text())["frame"] == 5 % 3
    play = json.loads((tmp_path / "playing.json").read_text())["play"]
    assert play["rate"] == 30 and play["steps_per_second"] > 0
    # the window's context is EGL's, which a series' reader shares: the steps played after
    # the first are drawn from the texture the reader wrote (step 2, 0 as playback wraps
    # round, 1, then 2 again at the stats), and the paused frame, step 2 drawn from it, is
    # the step's offscreen image
    assert play["staged"] == 3
    assert json.loads((tmp_path / "played.json").read_text())["play"]["staged"] == 4
    paused = np.asarray(Image.open(tmp_path / "paused.png"))
    assert diff(paused, refs[2]) <= WINDOW_TOLERANCE
    # screenshots while playing are written (where full-quality frames cannot keep up with
    # 120 steps/s, as here, the window shows interaction quality all along): the volume's a
    # full-quality still of a step, the window's the whole window
    fast = json.loads((tmp_path / "fast.json").read_text())
    shot = np.asarray(Image.open(tmp_path / "playing.png"))
    assert min(diff(shot, ref) for ref in refs) <= WINDOW_TOLERANCE, fast["play"]
    window = Image.open(tmp_path / "window.png")
    assert window.size[0] > 80 and window.size[1] >= 80


@pytest.mark.parametrize(
    "make_args, message",
    [
        (lambda d, t: [t / "missing.nrrd"], "missing.nrrd"),
        (lambda d, t: [d / "engine.nrrd", d / "tooth.nrrd"], "same dims"),
        (lambda d, t: [d / "engine.nrrd", "--script", t / "nope.json"], "nope.json"),
        (lambda d, t: [d / "engine.nrrd", "--slices-per-pass", "65"], "slices"),
        (lambda d, t: [d / "engine.nrrd"], "cannot open a window"),  # no DISPLAY
    ],
)
def test_bad_input_is_one_line_and_status_2(datasets, tmp_path, make_args, message):
    p = subprocess.run(
        [sys.executable, "-m", "mspp.cli", "view", *map(str, make_args(datasets, tmp_path))],
        capture_output=True,
        text=True,
        timeout=120,
        env={k: v for k, v in os.environ.items() if k != "DISPLAY"},
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mspp: error:"), p.stderr
    assert message in lines[0]


def test_slices_per_pass_beyond_the_gpus_targets_is_one_line(xvfb, tmp_path, datasets, gl):
    # known only once the window's context is: the viewer checks n before its first frame
    from mspp.gpu.context import max_color_attachments

    n = max_color_attachments(gl) + 1
    args = [datasets / "engine.nrrd", "--method", "mspp", "--slices-per-pass", n]
    p = run_view(xvfb, args, [], tmp_path)
    assert p.returncode == 2
    assert (
        p.stderr.strip()
        == f"mspp: error: mspp takes 1..{n - 1} slices per pass on this GPU, got {n}"
    )


def test_bad_script_event_is_refused(tmp_path):
    from mspp.errors import InputError
    from mspp.viewer.script import check_events

    with pytest.raises(InputError, match="event 1"):
        check_events([{"type": "wait", "frames": 1}, {"type": "fly"}])
    with pytest.raises(InputError, match="pairs"):
        check_events([{"type": "drag", "from": [1], "to": [2, 3]}])


# -- the pure parts ----------------------------------------------------------------------------


def test_orbit_zoom_pan_arithmetic():
    extents = np.array([1.0, 1.0, 1.0])
    cam = Camera(azimuth=30, elevation=20)
    o = controls.orbit(cam, 10, -5)
    assert o.azimuth == pytest.approx(30 - 10 * controls.ORBIT_DEG_PER_PIXEL)
    assert o.elevation == pytest.approx(20 - 5 * controls.ORBIT_DEG_PER_PIXEL)
    assert controls.orbit(cam, 0, 1e6).elevation == controls.MAX_ELEVATION
    z = controls.zoom(cam, 1, extents)
    assert z.resolved_distance(extents) == pytest.approx(
        cam.resolved_distance(extents) * controls.ZOOM_PER_STEP
    )
    far = controls.zoom(cam, -1000, extents)
    assert far.resolved_distance(extents) == pytest.approx(20 * cam.resolved_distance(extents))
    p = controls.pan(cam, 10, 0, extents, 100)
    right = cam.basis()[0]
    moved = np.asarray(p.target) - np.asarray(cam.target)
    assert np.dot(moved, right) < 0 and np.allclose(np.cross(moved, right), 0, atol=1e-12)


@pytest.mark.parametrize(
    ("button", "mods", "moves"),
    [
        ("left", (), "orbit"),
        ("left", ("shift",), "light"),
        ("left", ("ctrl",), "light"),
        ("left", ("Control",), "light"),  # jupyter_rfb's spelling
        ("left", ("Shift", "Alt"), "light"),
        ("left", ("alt",), "orbit"),
        ("right", (), "pan"),
        ("middle", ("shift",), "pan"),
    ],
)
def test_one_drag_mapping_for_window_notebook_and_page(button, mods, moves):
    """controls.drag: what the window, the notebook widget and mspp serve all do with a drag."""
    from types import SimpleNamespace

    vol = SimpleNamespace(extents=np.array([1.0, 0.5, 0.25]))
    cam, light = Camera(azimuth=30, elevation=20), DirectionalLight()
    state = SimpleNamespace(camera=cam, light=light, volume=vol)
    controls.drag(state, button, frozenset(mods), 12.0, -3.0, 200)
    want = {
        "orbit": (controls.orbit(cam, 12.0, -3.0), light),
        "light": (cam, controls.move_light(light, cam, 12.0, -3.0)),
        "pan": (controls.pan(cam, 12.0, -3.0, vol.extents, 200), light),
    }[moves]
    assert (state.camera, state.light) == want
    assert state.camera != cam or state.light != light


def test_light_drag_keeps_space_and_turns():
    cam = Camera(azimuth=10, elevation=5)
    # along the view direction, so perpendicular to the camera's up axis in either space
    for space, direction in (("view", (0, 0, -1)), ("world", tuple(cam.view_direction()))):
        light = DirectionalLight(direction=direction, space=space)
        moved = controls.move_light(light, cam, 100, 0)
        assert moved.space == space
        angle = np.degrees(
            np.arccos(np.clip(light.world_direction(cam) @ moved.world_direction(cam), -1, 1))
        )
        assert angle == pytest.approx(100 * controls.LIGHT_DEG_PER_PIXEL)


def test_tf_edits_keep_points_ordered():
    tf = TransferFunction.preset("grayscale")
    a = tfeditor.add_opacity(tf, 0.5, 0.7)
    assert (0.5, 0.7) in a.opacity and len(a.opacity) == len(tf.opacity) + 1
    i = a.opacity.index((0.5, 0.7))
    m = tfeditor.move_opacity(a, i, 5.0, 2.0)  # past its right neighbour: stops before it
    assert m.opacity[i][0] < m.opacity[i + 1][0] and m.opacity[i][1] == 1.0
    assert tfeditor.delete_opacity(m, i).opacity == tf.opacity
    c = tfeditor.add_color(tf, 0.25)
    assert len(c.color) == len(tf.color) + 1
    assert tfeditor.move_color(c, 1, 0.3, (1, 0, 0)).color[1] == (0.3, 1.0, 0.0, 0.0)
    assert tfeditor.delete_color(c, 1).color == tf.color
    assert len(tfeditor.delete_color(tf, 0).color) == 2  # the last two points stay


def headsq_state(headsq, **kw) -> ViewerState:
    """A viewer state of headsq (window 0..1000, ct-bone) with the default scene."""
    from mspp.scene import Illumination

    return ViewerState(
        frames=[headsq.with_window((0, 1000))],
        tf=TransferFunction.preset("ct-bone"),
        camera=Camera(),
        light=DirectionalLight(),
        illumination=Illumination(),
        settings=RenderSettings(),
        **kw,
    )


def test_state_setters_validate(headsq):
    from mspp.errors import InputError

    # max_targets: the GPU's colour attachments, as the window's renderer tells it
    st = headsq_state(headsq, max_targets=8)
    set_value(st, "method", "half-angle")
    set_value(st, "window", "full")
    assert st.window == headsq.value_range
    set_value(st, "light_color", "255,0,0")
    assert st.light.color == (1.0, 0.0, 0.0)
    set_value(st, "crop", "0,1,0.25,0.75,0,1")
    set_value(st, "clip", "1,0,0,0 0,0,-1,0.2")  # planes as describe() writes them
    assert st.settings.crop == (0, 1, 0.25, 0.75, 0, 1)
    assert st.settings.clip_planes == ((1, 0, 0, 0), (0, 0, -1, 0.2))
    set_value(st, "crop_box", True)
    assert st.show_crop_box
    for name, value in [("crop", (0, 1, 0.5, 0.5, 0, 1)), ("clip", [(0, 0, 0, 1)])]:
        with pytest.raises(InputError):
            set_value(st, name, value)
    for name, value in [("method", "nope"), ("frame", 3), ("x", 1), ("translucency", -1)]:
        with pytest.raises(InputError):
            set_value(st, name, value)
    assert st.settings.method == "half-angle"
    set_value(st, "method", "mspp")
    with pytest.raises(InputError, match=r"1\.\.8"):
        set_value(st, "slices_per_pass", 9)  # one light attachment per slice: 8 at most
    assert st.preview_slices() == "auto"  # the default: the planner's count at quality / 4
    set_value(st, "slices", 256)
    assert st.preview_slices() == 256 // 4


def test_light_volume_while_the_light_is_fixed_to_the_volume(headsq):
    st = headsq_state(headsq)
    assert not st.settings.light_volume  # the light follows the camera: every move rebuilds
    set_value(st, "light_space", "world")
    assert st.settings.light_volume
    world = replace(headsq_state(headsq), light=DirectionalLight(space="world"))
    assert world.settings.light_volume  # made with the light fixed to the volume
    set_value(world, "light_volume", False)  # the panel's checkbox
    assert not world.settings.light_volume
    set_value(world, "light_volume", True)

    def divisor(preview: bool) -> int:
        return world.render_kwargs(preview)["light_volume_divisor"]

    assert divisor(False) == 2
    # an orbit keeps the full light volume in its preview frames
    world.camera = Camera(azimuth=40)
    assert divisor(True) == 2
    # a light drag or a transfer function edit builds a coarse one until the next still frame
    set_value(world, "light_direction", (0.2, -1.0, -0.5))
    assert divisor(True) == 4 and divisor(True) == 4
    assert divisor(False) == 2 and divisor(True) == 2
    set_value(world, "tf", "ct-soft")
    assert divisor(True) == 4
