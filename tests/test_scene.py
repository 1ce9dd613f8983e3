"""Scene dataclasses: validation messages, the transfer-function table, JSON (mspp.tfio),
camera frames."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mspp
from mspp import Camera, DirectionalLight, RenderSettings, TransferFunction, Volume, tfio
from mspp.scene import PRESETS, linear_to_srgb, srgb_to_linear


def test_lut_interpolates_control_points_in_linear_rgb():
    tf = TransferFunction(color=((0, 0, 0, 0), (1, 1, 0.5, 0)), opacity=((0, 0), (0.5, 1), (1, 1)))
    lut = tf.lut()
    assert lut.shape == (256, 4) and lut.dtype == np.float32
    s = np.linspace(0, 1, 256)
    np.testing.assert_allclose(lut[:, 0], srgb_to_linear(s), atol=1e-6)
    np.testing.assert_allclose(lut[:, 1], srgb_to_linear(0.5 * s), atol=1e-6)
    np.testing.assert_allclose(lut[:, 3], np.minimum(2 * s, 1), atol=1e-6)


def test_srgb_round_trip():
    c = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(c)), c, atol=1e-12)


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_and_json_round_trip(tmp_path, name):
    tf = TransferFunction.preset(name)
    path = tmp_path / "tf.json"
    mspp.save_tf(tf, path)
    assert mspp.load_tf(path) == tf
    assert not tf.is_empty


BARE_IMPORT = """
import sys, types
package = types.ModuleType("mspp")
package.__path__ = [sys.argv[1]]  # the package without its __init__, which imports everything
sys.modules["mspp"] = package
__import__(sys.argv[2])
print(" ".join(sorted(m for m in sys.modules if m.startswith("mspp."))))
"""


@pytest.mark.parametrize("module", ["mspp.scene", "mspp.paraview", "mspp.tfio"])
def test_tf_io_has_no_import_cycle(module):
    # tfio imports paraview, paraview imports scene; scene imports neither
    folder = str(Path(mspp.__file__).parent)
    out = subprocess.run(
        [sys.executable, "-c", BARE_IMPORT, folder, module],
        capture_output=True,
        text=True,
        check=True,
    )
    loaded = set(out.stdout.split())
    assert module in loaded
    if module == "mspp.scene":
        assert not loaded & {"mspp.paraview", "mspp.tfio"}, loaded


def test_tf_validation():
    with pytest.raises(mspp.InputError, match="increasing"):
        TransferFunction(color=((0.5, 1, 1, 1), (0.2, 1, 1, 1)), opacity=((0, 1),))
    with pytest.raises(mspp.InputError, match=r"\[0, 1\]"):
        TransferFunction(color=((0, 2, 1, 1),), opacity=((0, 1),))
    with pytest.raises(mspp.InputError, match="unknown transfer function preset"):
        TransferFunction.preset("nope")
    with pytest.raises(mspp.InputError, match='"color" and "opacity"'):
        tfio.from_dict({"colour": []})


def test_volume_validation_and_box():
    v = Volume(np.zeros((93, 64, 64), np.int16), spacing=(3.2, 3.2, 1.5))
    assert v.dims == (64, 64, 93)
    np.testing.assert_allclose(v.extents, [1, 1, 93 * 1.5 / (64 * 3.2)])
    assert v.reference_step == 1 / 93
    assert v.full_window == (0.0, 1.0)  # constant volume: widened, not a division by 0
    assert v.effective_window == (-1.0, 0.0)  # auto: the value at s = 1, where TFs are opaque
    with pytest.raises(mspp.InputError, match="3-D"):
        Volume(np.zeros((4, 4)))
    with pytest.raises(mspp.InputError, match="positive"):
        Volume(np.zeros((2, 2, 2)), spacing=(1, 0, 1))
    with pytest.raises(mspp.InputError, match="LO < HI"):
        Volume(np.zeros((2, 2, 2)), window=(3, 3))


@pytest.mark.parametrize("up", ["+y", "-y", "+z", "-z", "+x", "-x"])
@pytest.mark.parametrize("az,el", [(0, 0), (30, 20), (-120, 80), (200, -90)])
def test_camera_basis_is_a_rotation(up, az, el):
    cam = Camera(azimuth=az, elevation=el, up=up)
    b = cam.basis()
    np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(b) == pytest.approx(1.0)
    ext = np.array([1.0, 0.8, 0.5])
    # the target projects to the image centre
    m = cam.projection_matrix(ext, 1.0) @ cam.view_matrix(ext)
    p = m @ np.array([0, 0, 0, 1.0])
    np.testing.assert_allclose(p[:2] / p[3], 0, atol=1e-12)


def test_light_in_view_space_turns_with_camera():
    light = DirectionalLight(direction=(0, 0, -1))
    for az in (0, 45, 170):
        cam = Camera(azimuth=az, elevation=10)
        np.testing.assert_allclose(light.world_direction(cam), cam.view_direction(), atol=1e-12)
    world = DirectionalLight(direction=(0, -2, 0), space="world")
    np.testing.assert_allclose(world.world_direction(Camera(azimuth=77)), [0, -1, 0])


def test_settings_validation():
    with pytest.raises(mspp.InputError, match="slices must be"):
        RenderSettings(slices=0)
    with pytest.raises(mspp.InputError, match="precision"):
        RenderSettings(precision="float64")
    with pytest.raises(mspp.InputError, match="background"):
        RenderSettings(background=(1, 1))


def test_suggested_window_leaves_out_the_background(rng):
    # noisy background around 60, an object at 150..250 in a quarter of the voxels
    a = rng.normal(60, 5, size=(32, 32, 32))
    a[8:24, 8:24, 8:24] = rng.uniform(150, 250, size=(16, 16, 16))
    v = Volume(np.clip(a, 0, 255).astype(np.uint8))
    lo, hi = v.suggested_window()
    assert 70 < lo < 150 and hi == v.value_range[1]
    # no background peak to leave out: a uniform ramp keeps its range
    ramp = Volume(np.arange(4096, dtype=np.float32).reshape(16, 16, 16))
    assert ramp.suggested_window()[0] < 100
    assert Volume(np.full((4, 4, 4), 7.0)).suggested_window() == (6.0, 7.0)
