"""Overlays (:mod:`mspp.overlays`) against computed answers: the scale bar's length against the
orthographic projection, the colour bar's pixels against the transfer function, the
orientation marker's end points against the camera's rotation, labels drawn; ``--overlay``
parsing and errors; off by default in ``mspp render``, on in ``mspp view`` (Xvfb) and the
notebook widget; the readers' units and patient axes."""

from __future__ import annotations

import json
import math

import nrrd
import numpy as np
import pytest
from PIL import Image

import mspp
from mspp import overlays as ov
from mspp.cli import main
from mspp.errors import InputError
from mspp.io import ReadOptions
from mspp.windows import choose_window
from mspp.scene import Camera, TransferFunction, Volume

TF = TransferFunction(
    color=((0.0, 0.1, 0.2, 0.9), (0.5, 0.9, 0.3, 0.1), (1.0, 1.0, 0.95, 0.4)),
    opacity=((0.0, 0.0), (1.0, 0.8)),
    name="test",
)


def _volume(spacing=(0.5, 0.5, 2.0), meta=None, dims=(40, 30, 10)) -> Volume:
    nx, ny, nz = dims
    data = np.linspace(0, 1, nx * ny * nz, dtype=np.float32).reshape(nz, ny, nx)
    meta = {"units": "mm"} if meta is None else meta
    return Volume(data, spacing=spacing, window=(-20.0, 180.0), meta=meta)


def test_parse_overlays():
    assert ov.parse_overlays("axes,colorbar") == ("colorbar", "axes")
    assert ov.parse_overlays(" scale , axes ") == ("scale", "axes")
    assert ov.parse_overlays("none") == ov.parse_overlays("") == ov.parse_overlays(None) == ()
    assert ov.parse_overlays(["scale"]) == ("scale",)
    with pytest.raises(InputError, match="unknown overlay 'colourbar'"):
        ov.parse_overlays("colourbar")


def test_nice_numbers_and_ticks():
    assert [ov.nice(x) for x in (0.7, 1.0, 3.3, 7.9, 12.0, 499.0)] == [0.5, 1, 2, 5, 10, 200]
    for lo, hi in ((-20, 180), (0, 1), (-1000, 3000), (90, 255), (0.001, 0.0023)):
        t = ov.ticks(lo, hi)
        assert 3 <= len(t) <= 7 and lo - 1e-12 <= t[0] and t[-1] <= hi + 1e-12
        steps = np.diff(t)
        assert np.allclose(steps, steps[0])
        m = steps[0] / 10 ** math.floor(math.log10(steps[0]))
        assert min(abs(m - k) for k in (1, 2, 5)) < 1e-6


@pytest.mark.parametrize("size", [(512, 512), (640, 400)])
@pytest.mark.parametrize("azimuth", [0.0, 37.0])
def test_scale_bar_length_is_the_orthographic_projection(size, azimuth):
    vol = _volume()
    cam = Camera(azimuth=azimuth, elevation=15.0, projection="orthographic", fov=40.0)
    w, h = size
    # orthographic: the view's half-height is distance * tan(fov / 2) world units; the box's
    # largest physical side (40 x 0.5 = 20 mm along x ... 10 x 2 = 20 along z) is 1 world unit
    top = cam.resolved_distance(vol.extents) * math.tan(math.radians(40.0) / 2)
    per_mm = (h / 2) / top / 20.0
    bar = ov.scale_bar(vol, cam, size)
    assert bar.unit == "mm" and bar.label == f"{bar.length:g} mm"
    assert bar.pixels == pytest.approx(bar.length * per_mm, rel=1e-9)
    assert bar.pixels <= 0.25 * w < 2.5 * bar.pixels  # the longest 1-2-5 length in a quarter
    assert bar.length in [m * 10.0**k for k in range(-3, 4) for m in (1, 2, 5)]
    # what is drawn: the bar's row, opaque from its left end, bar.pixels long within 1 px
    layer = ov.layer(size, vol, TF, cam, ["scale"])
    x0, y = (round(v) for v in bar.start)
    row = layer[y, :, :3].min(axis=1) == 255  # white
    run = np.flatnonzero(row)
    assert run[0] == x0 and abs(len(run) - bar.pixels) <= 1
    assert np.all(np.diff(run) == 1)


def test_scale_bar_units():
    cam = Camera(projection="orthographic")
    assert ov.scale_bar(_volume(meta={"format": "npy"}), cam, (256, 256)).unit == "units"
    plain = _volume(spacing=(1, 1, 1), meta={})
    assert ov.scale_bar(plain, cam, (256, 256)).unit == "voxels"


def test_perspective_scale_is_at_the_target_depth():
    vol = _volume()
    cam = Camera(azimuth=20.0, fov=30.0)
    h = 300
    top = cam.resolved_distance(vol.extents) * math.tan(math.radians(30.0) / 2)
    per_mm = (h / 2) / top / 20.0
    assert ov.pixels_per_unit(vol, cam, (400, h)) == pytest.approx(per_mm, rel=1e-9)


@pytest.mark.parametrize("size", [(512, 512), (1024, 768)])
def test_colour_bar_pixels_are_the_transfer_function(size):
    vol = _volume()
    bar = ov.colorbar(vol, size)
    layer = ov.layer(size, vol, TF, Camera(), ["colorbar"])
    x0, y0, x1, y1 = bar.colour
    rows = np.arange(y0, y1)
    s = np.array([bar.s_at(y) for y in rows])
    assert s[0] == pytest.approx(1.0) and s[-1] == pytest.approx(0.0)
    want = np.round(ov.tf_srgb(TF, s) * 255)
    for x in (x0, (x0 + x1) // 2, x1 - 1):
        got = layer[y0:y1, x, :3].astype(int)
        assert np.abs(got - want).max() <= 1
        assert np.all(layer[y0:y1, x, 3] == 255)
    # composed over an image, the strip keeps those colours
    image = np.full((size[1], size[0], 4), 30, np.uint8)
    image[..., 3] = 255
    out = ov.compose(image, layer)
    assert np.abs(out[y0:y1, x0, :3].astype(int) - want).max() <= 1
    # the opacity strip: transparent values show the checkerboard, opaque ones their colour
    ox0, _, ox1, _ = bar.opacity
    bottom = layer[y1 - 1, ox0:ox1, :3].astype(int)  # s = 0: opacity 0
    assert {tuple(p) for p in bottom} <= set(ov.CHECKER)
    # the ticks: values in the window, at their rows, each with a label right of the bar
    lo, hi = vol.effective_window
    assert [t[0] for t in bar.ticks] == ov.ticks(lo, hi)
    fs = ov.font_size(size)
    for value, y, _text in bar.ticks:
        assert bar.value_at(y) == pytest.approx(value)
        label = layer[round(y) - fs // 3 : round(y) + fs // 3, ox1 + fs // 2 : ox1 + 3 * fs]
        assert (label[..., 3] > 0).sum() > fs  # text there


def _expected_ends(cam: Camera, size, patient: bool):
    w, h = size
    fs = ov.font_size(size)
    r = min(w, h) / 12
    cx, cy = w - fs - 1.6 * fs - r, h - fs - 1.6 * fs - r
    b = cam.basis()
    out = {}
    for i in range(3):
        sign = -1.0 if patient and b[2, i] < 0 else 1.0
        label = ov.PATIENT_LETTERS[i][sign < 0] if patient else "xyz"[i]
        out[label] = (cx + sign * r * b[0, i], cy - sign * r * b[1, i])
    return out


@pytest.mark.parametrize("patient", [False, True])
@pytest.mark.parametrize("up,azimuth", [("+y", 30.0), ("+z", 200.0), ("-z", -70.0)])
def test_axes_marker_ends_are_the_projected_axes(patient, up, azimuth):
    meta = {"axes": "LPS"} if patient else {}
    vol = _volume(meta=meta)
    cam = Camera(azimuth=azimuth, elevation=25.0, up=up)
    size = (512, 512)
    lines = ov.axes_marker(vol, cam, size)
    want = _expected_ends(cam, size, patient)
    assert {line.label for line in lines} == set(want)
    for line in lines:
        assert np.allclose(line.end, want[line.label], atol=1e-9)
    assert [line.toward for line in lines] == sorted(line.toward for line in lines)
    if patient:  # the ends shown point towards the viewer
        assert all(line.toward >= 0 for line in lines)
    layer = ov.layer(size, vol, TF, cam, ["axes"])
    for line in lines:
        (sx, sy), (ex, ey) = line.start, line.end
        if math.hypot(ex - sx, ey - sy) < 12:
            continue
        mx, my = round(0.5 * (sx + ex)), round(0.5 * (sy + ey))
        colour = np.array(ov.AXIS_COLOURS[line.axis])
        if line.toward < 0:
            colour = np.round(0.55 * colour)
        patch = layer[my - 1 : my + 2, mx - 1 : mx + 2, :3].reshape(-1, 3).astype(int)
        assert np.abs(patch - colour).max(axis=1).min() <= 1  # the line's colour there


def test_axes_labels_are_drawn():
    vol = _volume(meta={"axes": "LPS"})
    cam = Camera(azimuth=30.0, elevation=20.0, up="+z")
    size = (512, 512)
    layer = ov.layer(size, vol, TF, cam, ["axes"])
    fs = ov.font_size(size)
    for line in ov.axes_marker(vol, cam, size):
        d = np.subtract(line.end, line.start)
        n = np.hypot(*d)
        x, y = np.add(line.end, d / n * 0.75 * fs) if n > 1e-6 else line.end
        box = layer[
            round(y) - fs // 3 : round(y) + fs // 3, round(x) - fs // 3 : round(x) + fs // 3
        ]
        colour = np.array(ov.AXIS_COLOURS[line.axis])
        hit = np.abs(box[..., :3].astype(int) - colour).max(axis=-1) <= 2
        assert hit.sum() >= 3, line.label


def test_compose():
    image = np.zeros((2, 2, 4), np.uint8)
    image[..., :3] = 100
    image[..., 3] = 255
    layer = np.zeros((2, 2, 4), np.uint8)
    layer[0, 0] = (200, 0, 50, 255)
    layer[0, 1] = (200, 0, 50, 51)  # alpha 0.2
    out = ov.compose(image, layer)
    assert tuple(out[0, 0]) == (200, 0, 50, 255)
    assert tuple(out[0, 1]) == (120, 80, 90, 255)
    assert np.array_equal(out[1], image[1])
    # over a transparent image: straight colour, alpha a + b (1 - a)
    clear = image.copy()
    clear[..., 3] = 0
    out = ov.compose(clear, layer)
    assert tuple(out[0, 1]) == (200, 0, 50, 51) and tuple(out[1, 0]) == (100, 100, 100, 0)
    with pytest.raises(InputError):
        ov.compose(image, layer[:1])


@pytest.mark.parametrize("size", [(1, 1), (8, 8), (16, 12), (3000, 200)])
def test_any_image_size_and_window(size):
    vol = Volume(np.zeros((5, 6, 7), np.float32), window=(0.0, 1e30))
    layer = ov.layer(size, vol, TF, Camera(distance=50.0))
    assert layer.shape == (size[1], size[0], 4)
    assert [t[2] for t in ov.colorbar(vol, size).ticks][:2] == ["0", "2e+29"]


def test_font_scales_with_the_image():
    assert ov.font_size((512, 512)) == 16 and ov.font_size((1024, 1024)) == 32
    assert ov.font_size((64, 64)) == 9


def test_renderer_overlays_compose_over_the_image(make_renderer):
    vol = _volume()
    r = make_renderer((96, 80), settings=mspp.RenderSettings(slices=32, light_size=64))
    cam = Camera(projection="orthographic")
    plain = r.render(vol, tf=TF, camera=cam)
    with_overlays = r.render(vol, tf=TF, camera=cam, overlays="colorbar,scale,axes")
    assert np.array_equal(with_overlays, ov.draw(plain, vol, TF, cam))
    assert not np.array_equal(with_overlays, plain)


# -- the command line -----------------------------------------------------------------------


def _npy(tmp_path):
    path = tmp_path / "vol.npy"
    np.save(path, _volume().data)
    return path


RENDER = ["--size", "64x56", "--slices", "24", "--light-size", "32", "--tf", "viridis"]


def test_render_has_no_overlays_by_default(tmp_path, gl):
    src = _npy(tmp_path)
    for name, extra in (("plain", []), ("none", ["--overlay", "none"])):
        assert main(["render", str(src), "-o", str(tmp_path / f"{name}.png"), *RENDER, *extra]) == 0
    extra = ["--overlay", "colorbar,scale,axes", "--spacing", "0.5,0.5,2"]
    assert main(["render", str(src), "-o", str(tmp_path / "over.png"), *RENDER, *extra]) == 0
    plain, none, over = (
        np.asarray(Image.open(tmp_path / f"{k}.png")) for k in ("plain", "none", "over")
    )
    assert np.array_equal(plain, none)
    assert (
        main(["render", str(src), "-o", str(tmp_path / "sp.png"), *RENDER, extra[-2], extra[-1]])
        == 0
    )
    base = np.asarray(Image.open(tmp_path / "sp.png"))
    vol = mspp.load(src, ReadOptions(spacing=(0.5, 0.5, 2)))
    layer = ov.layer((64, 56), vol, TransferFunction.preset("viridis"), Camera(), ov.OVERLAYS)
    assert np.array_equal(over, ov.compose(base, layer))
    assert np.array_equal(over[layer[..., 3] == 0], base[layer[..., 3] == 0])


@pytest.mark.parametrize("value", ["colorbar,ruler", "axis", "none,axes"])
def test_bad_overlay_is_one_line_and_status_2(tmp_path, capsys, value):
    out = tmp_path / "out.png"
    with pytest.raises(SystemExit) as exc:
        main(["render", str(_npy(tmp_path)), "-o", str(out), "--overlay", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mspp: error:") and "overlay" in err[0]
    assert not out.exists()


# -- readers ------------------------------------------------------------------------------


def test_readers_record_units_and_patient_axes(tmp_path, dicom_series):
    import nibabel as nib

    a = np.arange(4 * 5 * 6, dtype=np.int16).reshape(6, 5, 4)
    header = {
        "space": "left-posterior-superior",
        "space directions": np.diag([0.7, 0.7, 2.0]),
        "space units": ["mm", "mm", "mm"],
    }
    nrrd.write(str(tmp_path / "p.nrrd"), a.transpose(2, 1, 0), header)
    v = mspp.load(tmp_path / "p.nrrd")
    assert v.meta["units"] == "mm" and v.meta["axes"] == "LPS" and ov.patient_axes(v)
    nrrd.write(str(tmp_path / "s.nrrd"), a.transpose(2, 1, 0), {"spacings": [1, 1, 1]})
    v = mspp.load(tmp_path / "s.nrrd")
    assert "units" not in v.meta and not ov.patient_axes(v)
    img = nib.Nifti1Image(a.transpose(2, 1, 0), np.diag([0.7, 0.7, 2.0, 1.0]))
    img.header.set_xyzt_units("mm")
    nib.save(img, str(tmp_path / "n.nii"))
    v = mspp.load(tmp_path / "n.nii")
    assert v.meta["units"] == "mm" and ov.patient_axes(v)
    v = mspp.load(dicom_series)
    assert v.meta["units"] == "mm" and ov.patient_axes(v)


# -- the viewer and the notebook ----------------------------------------------------------


def test_viewer_shows_overlays_by_default(xvfb, tmp_path, datasets, make_renderer):
    from .test_viewer import diff, offscreen, run_view

    engine = datasets / "engine.nrrd"
    scene = ["--tf", "engine", "--slices", "48", "--size", "200x160", "--light-size", "64"]
    events = [
        {"type": "wait", "frames": 2},
        {"type": "screenshot", "path": "on.png"},
        {"type": "set", "name": "overlays", "value": "scale"},
        {"type": "wait", "frames": 1},
        {"type": "screenshot", "path": "scale.png"},
        {"type": "set", "name": "overlays", "value": []},
        {"type": "wait", "frames": 1},
        {"type": "screenshot", "path": "off.png"},
        {"type": "stats", "path": "stats.json"},
    ]
    p = run_view(xvfb, [engine, *scene], events, tmp_path)
    assert p.returncode == 0, p.stderr
    shot = {k: np.asarray(Image.open(tmp_path / f"{k}.png")) for k in ("on", "scale", "off")}
    ref = offscreen(make_renderer, [engine, *scene], rgba=True)
    assert diff(shot["off"], ref[..., :3]) <= 1
    vol = mspp.load(engine)
    tf = TransferFunction.preset("engine")
    vol = vol.with_window(choose_window(vol, None, tf))
    for name, which in (("on", ov.OVERLAYS), ("scale", ("scale",))):
        want = ov.compose(ref, ov.layer((200, 160), vol, tf, Camera(), which))[..., :3]
        assert diff(shot[name], want) <= 1, name
    assert diff(shot["on"], shot["off"]) > 100
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["viewer_gl_objects"].get("Texture") == 1  # the overlay layer's


def test_notebook_widget_shows_overlays(headsq, make_renderer):
    pytest.importorskip("jupyter_rfb")
    settings = mspp.RenderSettings(slices=32, light_size=64)
    vol = headsq.with_window((0, 1500))
    v = mspp.Viewer(vol, tf="ct-bone", size=(120, 100), settings=settings)
    try:
        image = v.screenshot()
        frame = v.get_frame()
        v.set("overlays", "none")
        off = v.screenshot()
    finally:
        v.close()
    r = make_renderer((120, 100), settings=settings)
    ref = r.render(vol, tf="ct-bone")
    tf = TransferFunction.preset("ct-bone")
    want = ov.compose(ref, ov.layer((120, 100), vol, tf, Camera(), ov.OVERLAYS))
    assert np.array_equal(image, want) and np.array_equal(frame, want)
    assert np.array_equal(off, ref)


def test_serve_frames_carry_the_overlays(make_renderer):
    pytest.importorskip("aiohttp")
    from mspp.scene import DirectionalLight, Illumination, RenderSettings
    from mspp.serve.session import Session
    from mspp.viewer.state import ViewerState

    vol = _volume()
    state = ViewerState(
        frames=[vol],
        tf=TF,
        camera=Camera(),
        light=DirectionalLight(),
        illumination=Illumination(),
        settings=RenderSettings(slices=24, light_size=32),
        overlays=ov.OVERLAYS,
    )
    job = Session(state, (96, 64)).next_job(0.0)
    assert job.kwargs["overlays"] == ov.OVERLAYS
    r = make_renderer((96, 64))
    image = r.render(job.volume, size=job.size, **job.kwargs)
    plain = r.render(job.volume, size=job.size, **{**job.kwargs, "overlays": ()})
    assert np.array_equal(image, ov.compose(plain, ov.layer((96, 64), vol, TF, Camera())))
