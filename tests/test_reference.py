"""The GPU ``half-angle`` image against the NumPy reference of ALGORITHMS.md §4 (§8 equivalence).

Tolerances were measured on Mesa llvmpipe at 48x48 (float32 buffers):

- synthetic float32 volume, 48 slices, 48x48 light buffer: bit-identical images in all three
  shadowed scenes (PSNR inf, max 0); without shadows the same except one channel of one pixel
  by 1/255 in the orthographic scene (86.5 dB). float32 textures are filtered in float, so only
  float32-vs-float64 rounding is left, and it rarely crosses an 8-bit rounding boundary.
- anisotropic box, 64x40 image: 72.2 dB, one pixel off by 4/255 (mean 0.0013/255). Its ray
  meets slice 22 within 7e-6 of the box's -y face, i.e. on the slice polygon's edge, where the
  rasteriser (float32 vertices, tie rules) and the reference's inside-the-box test disagree
  about one faint fragment. The Engine fills its box up to the faces, so there a tie costs
  more: over 8 random views (64 slices) two had one such pixel, 23/255 and 17/255 off, with
  the same data as float32. Hence the max bound skips the worst ``TIES`` pixels; PSNR and mean
  still count them.
- Engine (uint8), 64 slices, 64x64 light buffer: 58.5 dB, max 4/255, mean 0.07/255 (8 random
  views: 54.7-60.3 dB, all but tie pixels within 7/255). The same data uploaded as float32
  matches exactly, so the residue is llvmpipe's reduced-precision (8-bit weight) linear
  filtering of R8 textures, not the algorithm.

For scale, single deliberate bugs planted in the reference measured, as PSNR against the GPU
(front-to-back / back-to-front / Engine): volume sampled without the half-texel offset
36 / 43 / 25 dB; light buffer read without it 41 / 41 / 27; eye pass after the light pass of
its slice 31 / 47 / 23; slice planes shifted by dh/4 44 / 60 / 23; eye step dh instead of
dh/|wv.h| 41 / 56 / 49; light step dh 52 / 62 / 52; TF table read with 256 instead of 255
intervals 53 / 53 / 57; "under" for a back-to-front stack inf / 29 / 59. Every one fails a
synthetic case at the 60 dB bound, so the bounds sit between agreement and a real mistake.
Hardware GPUs typically filter with 8-bit fixed-point weights whatever the format; off llvmpipe
the synthetic cases fall back to the Engine's tolerance (not measured: no GPU was available).
"""

from __future__ import annotations

import numpy as np
import pytest

import mspp
from mspp.geometry import half_angle_direction
from mspp.reference import render_half_angle
from mspp.scene import Camera, DirectionalLight, TransferFunction, Volume

SIZE = (48, 48)
BACKGROUND = (0.1, 0.1, 0.1)

# A translucent blue-to-warm haze with a steep, nearly opaque top end (the ball).
TF = TransferFunction(
    color=((0.0, 0.3, 0.5, 0.9), (0.5, 0.95, 0.8, 0.6), (1.0, 1.0, 1.0, 1.0)),
    opacity=((0.0, 0.0), (0.05, 0.0), (0.55, 0.06), (0.8, 0.9), (1.0, 1.0)),
    name="test-haze",
)

PERSPECTIVE = Camera(azimuth=30.0, elevation=20.0, distance=2.0)
SCENES = {
    # dot(wv, wl) > 0: front-to-back ("under").
    "front-to-back": (PERSPECTIVE, DirectionalLight(), True),
    # Light travelling towards the viewer: back-to-front ("over").
    "back-to-front": (
        PERSPECTIVE,
        DirectionalLight(direction=(0.3, -0.2, 1.0), space="view"),
        False,
    ),
    "orthographic": (
        Camera(azimuth=-50.0, elevation=35.0, distance=2.0, projection="orthographic"),
        DirectionalLight(direction=(-1.0, -0.5, -0.3)),
        True,
    ),
}


def synthetic(
    camera: Camera,
    light: DirectionalLight,
    shape: tuple[int, int, int] = (40, 40, 40),
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> Volume:
    """A smooth Gaussian haze and a smooth opaque ball between it and the light.

    The ball sits towards the light from the centre so that its shadow falls across the haze
    and the shadow test is not vacuous.
    """
    extents = Volume(np.zeros(shape), spacing=spacing).extents
    z, y, x = np.meshgrid(
        *[((np.arange(n) + 0.5) / n - 0.5) * e for n, e in zip(shape, extents[::-1], strict=True)],
        indexing="ij",
    )
    p = np.stack([x, y, z], axis=-1)  # voxel centres in world space
    haze = 0.55 * np.exp(-np.sum(p**2, axis=-1) / (2 * 0.2**2))
    centre = -0.24 * light.world_direction(camera)
    r = np.linalg.norm(p - centre, axis=-1)
    ball = 1.0 / (1.0 + np.exp((r - 0.09) / 0.015))  # smooth edge over a few voxels
    data = np.maximum(haze, ball).astype(np.float32)
    return Volume(data, spacing=spacing, window=(0.0, 1.0))


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB over the RGB channels of two uint8 images (inf when identical)."""
    mse = np.mean((a[..., :3].astype(np.float64) - b[..., :3]) ** 2)
    return float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))


def abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a[..., :3].astype(np.int64) - b[..., :3])


def both(renderer, volume, **kw) -> tuple[np.ndarray, np.ndarray]:
    """The GPU half-angle image and the reference image of the same scene."""
    gpu = renderer.render(volume, method="half-angle", background=BACKGROUND, **kw)
    ref = render_half_angle(volume, size=renderer.size, background=BACKGROUND, **kw)
    return gpu, ref


# Pixels allowed beyond the max-diff bound: coverage ties (see the module notes).
TIES = 2


def tolerance(is_llvmpipe: bool, synthetic_volume: bool) -> tuple[float, int, float]:
    """(min PSNR dB, max abs diff, max mean abs diff) in 1/255 units; see the module notes."""
    if synthetic_volume and is_llvmpipe:
        return 60.0, 1, 0.01
    return 54.0, 8, 0.25


def check(gpu, ref, tol, size=SIZE) -> None:
    """PSNR and mean bounds over all pixels; the max bound over all but ``TIES`` pixels."""
    min_psnr, max_diff, max_mean = tol
    assert gpu.shape == ref.shape == (size[1], size[0], 4)
    assert (ref[..., 3] == 255).all()
    d = abs_diff(gpu, ref)
    per_pixel = np.sort(d.max(axis=-1).ravel())
    info = f"PSNR {psnr(gpu, ref):.1f} dB, max {d.max()}, mean {d.mean():.4f}, top {per_pixel[-4:]}"
    assert psnr(gpu, ref) >= min_psnr, info
    assert d.mean() <= max_mean, info
    assert per_pixel[-1 - TIES] <= max_diff, info


@pytest.mark.parametrize("scene", list(SCENES))
def test_synthetic_with_shadows(scene, make_renderer, is_llvmpipe):
    camera, light, front_to_back = SCENES[scene]
    wl = light.world_direction(camera)
    assert half_angle_direction(camera.view_direction(), wl)[1] is front_to_back
    volume = synthetic(camera, light)
    kw = dict(tf=TF, camera=camera, light=light, slices=48, light_size=48)
    gpu, ref = both(make_renderer(size=SIZE), volume, **kw)
    check(gpu, ref, tolerance(is_llvmpipe, True))
    # The shadow is real: switching it off moves the image by far more than the tolerance
    # (measured 26-28 dB, up to 110/255).
    unshadowed = render_half_angle(volume, size=SIZE, background=BACKGROUND, shadows=False, **kw)
    assert psnr(ref, unshadowed) < 35.0
    assert abs_diff(ref, unshadowed).max() > 60
    assert (ref[..., :3] <= unshadowed[..., :3].astype(np.int64) + 1).all()  # T <= 1 only darkens


@pytest.mark.parametrize("scene", list(SCENES))
def test_synthetic_without_shadows(scene, make_renderer, is_llvmpipe):
    camera, light, _ = SCENES[scene]
    kw = dict(tf=TF, camera=camera, light=light, slices=48, light_size=48, shadows=False)
    gpu, ref = both(make_renderer(size=SIZE), synthetic(camera, light), **kw)
    check(gpu, ref, tolerance(is_llvmpipe, True))


def test_synthetic_anisotropic_non_square(make_renderer, is_llvmpipe):
    """Unequal dims and spacing and a wide image pin the box, texture and aspect conventions."""
    camera, light, _ = SCENES["front-to-back"]
    volume = synthetic(camera, light, shape=(30, 44, 36), spacing=(1.0, 0.6, 1.4))
    size = (64, 40)
    kw = dict(tf=TF, camera=camera, light=light, slices=40, light_size=56)
    gpu, ref = both(make_renderer(size=size), volume, **kw)
    check(gpu, ref, tolerance(is_llvmpipe, True), size)


@pytest.fixture(scope="module")
def engine(datasets) -> Volume:
    return mspp.load(datasets / "engine.nrrd")


ENGINE_KW = dict(tf="engine", camera=Camera(), light=DirectionalLight(), slices=64, light_size=64)


def test_engine(engine, make_renderer, is_llvmpipe):
    gpu, ref = both(make_renderer(size=SIZE), engine, **ENGINE_KW)
    check(gpu, ref, tolerance(is_llvmpipe, False))


def test_engine_residue_is_r8_filtering(engine, make_renderer, is_llvmpipe):
    """With the Engine uploaded as float32 the llvmpipe image matches the reference exactly."""
    if not is_llvmpipe:
        pytest.skip("the float-filtering precision argument is about llvmpipe")
    as_float = Volume(engine.data.astype(np.float32), window=engine.effective_window)
    gpu, ref = both(make_renderer(size=SIZE), as_float, **ENGINE_KW)
    check(gpu, ref, (60.0, 1, 0.01))
