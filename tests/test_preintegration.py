"""Pre-integrated classification (ALGORITHMS.md §8, mspp.preintegration): the integral table
against closed forms, its point-sampling limit, the setting's plumbing, and the thin-peak
criterion: 64 pre-integrated slices come closer to a 1024-slice point-sampled image than 256
point-sampled ones."""

from __future__ import annotations

import numpy as np
import pytest

from mspp import Camera, TransferFunction, Volume
from mspp import preintegration
from mspp.figures import psnr
from mspp.reference import render_half_angle
from mspp.scene import RenderSettings, srgb_to_linear
from tests.test_render import flat_tf, to8


def _lut(alpha: np.ndarray, rgb=(1.0, 0.5, 0.25)) -> np.ndarray:
    lut = np.empty((len(alpha), 4), np.float32)
    lut[:, :3] = rgb
    lut[:, 3] = alpha
    return lut


def test_table_integrates_a_constant_opacity_in_closed_form():
    a0 = 0.3
    tab = preintegration.table(_lut(np.full(256, a0)))
    assert tab.shape == (preintegration.SIZE, 4) and not tab.flags.writeable
    s = np.arange(preintegration.SIZE) / (preintegration.SIZE - 1)
    tau = -np.log(1 - a0)
    np.testing.assert_allclose(tab[:, 3], tau * s, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(tab[:, 0], tau * s, rtol=1e-6, atol=1e-7)  # colour 1
    np.testing.assert_allclose(tab[:, 1], 0.5 * tau * s, rtol=1e-6, atol=1e-7)
    # any slab of a constant opacity: the opacity correction, the colour itself
    sf, sb = np.array([0.1, 0.7, 0.3]), np.array([0.6, 0.2, 0.3])
    for e in (0.25, 1.0, 3.0):
        out = preintegration.slab(_lut(np.full(256, a0)), sf, sb, e)
        np.testing.assert_allclose(out[:, 3], 1 - (1 - a0) ** e, rtol=1e-5)
        np.testing.assert_allclose(out[:, :3], [[1, 0.5, 0.25]] * 3, rtol=1e-5)


def test_slab_of_a_linear_ramp_and_of_a_step():
    # tau linear in s: alpha0 = 1 - exp(-k s) gives tau = k s, mean over [a, b] = k (a + b) / 2
    k = 4.0
    s = np.arange(256) / 255
    lut = _lut(1 - np.exp(-k * s))
    sf, sb = np.array([0.1, 0.9, 0.25]), np.array([0.5, 0.3, 0.75])
    out = preintegration.slab(lut, sf, sb, 1.0)
    # the 1-D table is linear in alpha0 between entries, not in tau: 1e-4 of that curvature
    np.testing.assert_allclose(out[:, 3], 1 - np.exp(-k * (sf + sb) / 2), rtol=2e-4)
    # a step of the colour at s = 0.5 under a constant opacity: the mean colour of the slab
    lut = _lut(np.full(256, 0.5))
    lut[:128, 0], lut[128:, 0] = 0.0, 1.0
    out = preintegration.slab(lut, np.array([0.25]), np.array([0.75]), 1.0)
    assert out[0, 0] == pytest.approx(0.5, abs=0.01)


def test_centroid_of_a_constant_and_of_a_linear_extinction():
    """Where a slab's extinction lies: its middle for a constant opacity; for tau = k s over
    [a, b] the mean scalar (2/3) (b^3 - a^3) / (b^2 - a^2), as a fraction of the slab."""
    sf, sb = np.array([0.1, 0.7, 0.3, 0.4]), np.array([0.6, 0.2, 0.3005, 0.9])
    u = preintegration.centroid(_lut(np.full(256, 0.3)), sf, sb)
    np.testing.assert_allclose(u, 0.5, atol=1e-3)
    k = 4.0
    lut = _lut(1 - np.exp(-k * np.arange(256) / 255))
    a, b = sf[[0, 1, 3]], sb[[0, 1, 3]]
    mean = 2 / 3 * (b**3 - a**3) / (b**2 - a**2)
    np.testing.assert_allclose(preintegration.centroid(lut, a, b), (mean - a) / (b - a), atol=2e-3)
    # a thin peak inside the slab: the light is looked up at the peak
    peak = np.zeros(256)
    peak[200] = 0.9
    u = preintegration.centroid(_lut(peak), np.array([0.0, 1.0]), np.array([1.0, 0.0]))
    np.testing.assert_allclose(u, [200 / 255, 1 - 200 / 255], atol=2e-3)
    assert preintegration.centroid(_lut(np.zeros(256)), sf, sb).tolist() == [0.5] * 4


def test_self_shadow_in_closed_form():
    """A slab of one extinction crossed by the eye over tau_e and by the light over r tau_e
    scatters (tau_e / (tau_e + tau_l)) (1 - exp(-(tau_e + tau_l))) of the light at its plane:
    over alpha, 1 for r = 0, 1 - r tau_e / 2 for a thin slab, 1 / (1 + r) when opaque."""
    alpha = np.array([1e-7, 0.01, 0.3, 0.9, 1 - 1e-6])
    tau = -np.log1p(-alpha)
    np.testing.assert_allclose(preintegration.self_shadow(alpha, 0.0), 1.0, rtol=1e-12)
    for r in (0.5, 1.0, 3.0):
        want = (1 / (1 + r)) * -np.expm1(-tau * (1 + r)) / alpha
        np.testing.assert_allclose(preintegration.self_shadow(alpha, r), want, rtol=1e-9)
        assert preintegration.self_shadow(1e-9, r) == pytest.approx(1 - 0.5 * r * 1e-9)
        assert preintegration.self_shadow(1 - 1e-6, r) == pytest.approx(1 / (1 + r), rel=1e-5)
    assert preintegration.self_shadow(0.0, 1.0) == 1.0


def test_slab_reduces_to_point_sampling_where_the_ends_agree():
    rng = np.random.default_rng(3)
    lut = _lut(rng.random(256) ** 2, rgb=(0.2, 0.4, 0.6))
    lut[:, 0] = rng.random(256)
    sf = rng.random(200)
    sb = np.clip(sf + rng.uniform(-1, 1, 200) * 1e-4, 0, 1)
    out = preintegration.slab(lut, sf, sb, 0.7)
    x = (sf + sb) / 2 * 255  # sampled at the slab's mean scalar
    i = np.floor(x).astype(int)
    f = x - i
    j = np.minimum(i + 1, 255)
    point = (1 - f)[:, None] * lut[i] + f[:, None] * lut[j]
    np.testing.assert_allclose(out[:, 3], 1 - (1 - point[:, 3]) ** 0.7, atol=2e-4)
    np.testing.assert_allclose(out[:, 0], point[:, 0], atol=2e-3)


def test_the_setting_reaches_the_frame(make_renderer):
    assert RenderSettings().preintegrate is True
    r = make_renderer((16, 16))
    vol = Volume(np.linspace(0, 1, 8**3, dtype=np.float32).reshape(8, 8, 8))
    for on in (True, False):
        plan = r.plan(vol, slices=8, preintegrate=on)
        assert plan.frame.preintegrate is on
        sampling = [p for p in plan.passes if p.kind in ("fused-eye", "fused-light")]
        assert sampling and all(("PREINT", int(on)) in p.program.defines for p in sampling)
        assert plan.textures["preint"].size == (preintegration.SIZE, 2)


def _peak_scene(width: float):
    n = 64
    z, y, x = np.mgrid[0:n, 0:n, 0:n] / (n - 1) - 0.5
    f = np.sqrt(x**2 + y**2 + z**2) + 0.15 * np.sin(6 * x) * np.cos(5 * y)
    vol = Volume(f.astype(np.float32), window=(0.0, 0.8))
    tf = TransferFunction(
        color=((0, 1, 0.8, 0.5), (1, 1, 0.8, 0.5)),
        opacity=((0, 0), (0.5 - width, 0), (0.5, 0.9), (0.5 + width, 0), (1, 0)),
    )
    return vol, tf


@pytest.mark.parametrize("shadows", [False, True])
def test_thin_peak_preintegrated_against_point_sampled(make_renderer, shadows):
    """ALGORITHMS.md §8's criterion, a TF of one peak 0.008 of the value range wide on a smooth
    field (a shell), PSNR against 1024 point-sampled slices: 64 pre-integrated slices beat 256
    point-sampled ones, without shadows and with them (the light looked up where the slab's
    extinction lies, the slab's own shadow: mspp.preintegration.centroid, self_shadow)."""
    vol, tf = _peak_scene(0.004)
    r = make_renderer((96, 96))
    kw = dict(
        tf=tf,
        camera=Camera(azimuth=30, elevation=20),
        shadows=shadows,
        light_size=96,
        method="mspp-fused",
        slices_per_pass=16,
        background=(0, 0, 0),
    )
    ref = r.render(vol, slices=1024, preintegrate=False, **kw)

    def score(n, pre):
        return psnr(r.render(vol, slices=n, preintegrate=pre, **kw), ref)

    pre64, point64, point256 = score(64, True), score(64, False), score(256, False)
    print(
        f"shadows {shadows}: 64 pre {pre64:.1f}, 64 point {point64:.1f}, 256 point {point256:.1f}"
    )
    assert pre64 > point64 + 15, (pre64, point64)
    assert pre64 > point256, (pre64, point256)


def test_gpu_equals_the_numpy_reference_point_sampled(make_renderer):
    """The reference's point-sampled path against the renderer's (the pre-integrated one is
    test_reference's default)."""
    vol, tf = _peak_scene(0.05)
    cam = Camera(azimuth=30, elevation=20, projection="orthographic")
    kw = dict(tf=tf, camera=cam, slices=48, light_size=48, background=(0.1, 0.1, 0.1))
    from mspp import DirectionalLight

    light = DirectionalLight()
    ref = render_half_angle(vol, light=light, size=(48, 48), preintegrate=False, **kw)
    r = make_renderer((48, 48))
    gpu = r.render(vol, light=light, method="half-angle", preintegrate=False, **kw)
    assert psnr(gpu, ref) >= 50
    pre = r.render(vol, light=light, method="half-angle", **kw)
    assert psnr(pre, ref) < psnr(gpu, ref)  # the setting changes the picture


@pytest.mark.parametrize("method", ["view-aligned", "half-angle", "mspp-fused"])
def test_every_ray_integrates_its_whole_chord_through_the_box(make_renderer, method):
    """A constant volume viewed obliquely: pre-integrated, each pixel's opacity is that of
    its ray's whole chord through the box, 1 - (1 - alpha0)^(L / d0), at a slice count of
    about one per voxel, also where the ray enters or leaves between two planes (the slab of
    the plane before the box keeps its part inside, the first plane's slab reaches back to the
    box's corner: clip.glsl, sample_segment). Point-sampled,
    the count of samples on a ray steps with where it enters: stripes of several 1/255."""
    from mspp.reference import _texel_centres, _unproject

    vol = Volume(np.ones((16, 20, 24), np.float32), spacing=(1.0, 1.0, 1.2))
    rgb, alpha0, bg, size = (0.9, 0.7, 0.4), 0.12, (0.1, 0.1, 0.1), (64, 56)
    cam = Camera(azimuth=33, elevation=21, projection="orthographic")
    r = make_renderer(size)
    kw = dict(tf=flat_tf(rgb, alpha0), camera=cam, method=method, background=bg, slices=24)
    kw.update(shadows=False, slices_per_pass=1 if method == "half-angle" else 16)
    pre = r.render(vol, **kw)[::-1].reshape(-1, 4)[:, :3].astype(int)  # GL's rows: bottom up
    point = r.render(vol, preintegrate=False, **kw)[::-1].reshape(-1, 4)[:, :3].astype(int)
    # each pixel centre's ray and its chord through the box
    ext = vol.extents
    eye_vp = cam.projection_matrix(ext, size[0] / size[1]) @ cam.view_matrix(ext)
    inv = np.linalg.inv(eye_vp)
    x, y = _texel_centres(*size)
    near = _unproject(inv, x, y, -1.0)
    ray = _unproject(inv, x, y, 1.0) - near
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    with np.errstate(divide="ignore"):
        a, b = (-ext / 2 - near) / ray, (ext / 2 - near) / ray
    t0, t1 = np.minimum(a, b).max(axis=1), np.maximum(a, b).min(axis=1)
    chord = np.maximum(t1 - t0, 0.0)
    trans = (1 - alpha0) ** (chord / vol.reference_step)
    want = to8(srgb_to_linear(rgb) * (1 - trans)[:, None] + srgb_to_linear(bg) * trans[:, None])
    inner = chord > 0
    assert inner.sum() > 600
    assert np.abs(pre[inner] - want[inner]).max() <= 1
    assert np.abs(point[inner] - want[inner]).max() >= 4  # the test tells them apart
