"""GPU rendering against computed answers (ALGORITHMS.md §8): empty transfer function, the
constant slab's closed form, a block's shadow exactly where it is projected, orthographic MIP
equal to ``a.max(axis)``, and MSPP equal to half-angle for every slices-per-pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mspp
from mspp import Camera, DirectionalLight, TransferFunction, Volume, preintegration
from mspp.methods import METHODS
from mspp.scene import linear_to_srgb, srgb_to_linear


def flat_tf(rgb, alpha) -> TransferFunction:
    """Same colour and reference opacity for every value."""
    return TransferFunction(color=((0.0, *rgb), (1.0, *rgb)), opacity=((0.0, alpha), (1.0, alpha)))


def fit_ortho(extents, axis_half_height: float, **kw) -> Camera:
    """Orthographic camera whose view height is exactly the box's (pixel centres on voxels)."""
    fov = 30.0
    return Camera(
        projection="orthographic",
        fov=fov,
        distance=axis_half_height / math.tan(math.radians(fov / 2)),
        **kw,
    )


SHADOWED = [(m.name, m.default_slices_per_pass) for m in METHODS.values() if m.casts_shadows]
"""Every method with volume shadows, at its example slices per pass (the registry's)."""
EQUAL_TO_HALF_ANGLE = [(name, n) for name, n in SHADOWED if METHODS[name].equals_half_angle]


def to8(linear):
    return np.round(linear_to_srgb(linear) * 255).astype(int)


# -- empty transfer function -------------------------------------------------------------------


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("shadows", [True, False])
def test_empty_tf_gives_background_exactly(make_renderer, rng, method, shadows):
    vol = Volume(rng.random((12, 10, 14)).astype(np.float32))
    bg = (0.2, 0.4, 0.6)
    r = make_renderer((40, 30))
    tf = TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0), (1, 0)))
    img = r.render(vol, tf=tf, method=method, shadows=shadows, slices=32, background=bg)
    assert img.shape == (30, 40, 4) and img.dtype == np.uint8
    expected = np.round(np.array(bg) * 255).astype(int)
    assert np.array_equal(img[..., :3].reshape(-1, 3), np.broadcast_to(expected, (1200, 3)))
    assert np.all(img[..., 3] == 255)


# -- constant-opacity slab: closed form --------------------------------------------------------


@pytest.mark.parametrize("slices", [16, 40, 128])
@pytest.mark.parametrize("alpha0", [0.02, 0.1, 0.5])
def test_slab_closed_form_unshadowed(make_renderer, slices, alpha0):
    vol = Volume(np.ones((16, 16, 16), np.float32))  # cube: d0 = 1/16
    rgb = (0.9, 0.6, 0.3)
    r = make_renderer((32, 32))
    cam = fit_ortho(vol.extents, 0.5, azimuth=0, elevation=0)
    # light along the view so the half-angle slices are view-aligned too (oblique slices cross a
    # ray a varying number of times: a staircase of up to 4/255 here, inherent to slicing)
    light = DirectionalLight(direction=(0, 0, -1))
    for method in ("view-aligned", "half-angle", "mspp"):
        img = r.render(
            vol,
            tf=flat_tf(rgb, alpha0),
            camera=cam,
            method=method,
            slices=slices,
            shadows=False,
            background=(0, 0, 0),
            slices_per_pass=3,
            light=light,
        )
        # N slices of step 1/N through a box of depth 1 = 16 reference steps
        a_total = 1 - (1 - alpha0) ** 16
        expected = to8(srgb_to_linear(rgb) * a_total)
        got = img[8:24, 8:24, :3].reshape(-1, 3).astype(int)
        assert np.abs(got - expected).max() <= 1, method


@pytest.mark.parametrize("method,n", [("half-angle", 1), ("mspp", 1), ("mspp", 4), ("mspp", 7)])
@pytest.mark.parametrize("alpha0", [0.05, 0.3])
def test_slab_closed_form_shadowed(make_renderer, method, n, alpha0):
    """Light along the view: slice k is lit by T = q^k, q = 1 - alpha (a geometric series).
    Pre-integrated (the default), each slab also shades its own far part: its light is scaled
    by g = (1 - q^2) / (2 alpha) (mspp.preintegration.self_shadow, eye and light steps equal)."""
    vol = Volume(np.ones((16, 16, 16), np.float32))
    rgb, ka, slices = (0.8, 0.8, 0.8), 0.25, 48
    r = make_renderer((32, 32))
    cam = fit_ortho(vol.extents, 0.5, azimuth=0, elevation=0)
    light = DirectionalLight(direction=(0, 0, -1), ambient=ka)
    alpha = 1 - (1 - alpha0) ** (16 / slices)
    q = 1 - alpha
    k = np.arange(slices)
    c = srgb_to_linear(rgb)
    for pre in (False, True):
        img = r.render(
            vol,
            tf=flat_tf(rgb, alpha0),
            camera=cam,
            light=light,
            method=method,
            slices=slices,
            slices_per_pass=n,
            background=(0, 0, 0),
            preintegrate=pre,
        )
        g = (1 - q**2) / (2 * alpha) if pre else 1.0
        assert g == pytest.approx(float(preintegration.self_shadow(alpha, 1.0)) if pre else 1)
        expected_lin = (q**k * alpha * (ka + (1 - ka) * g * q**k)).sum() * c
        # the same sum in closed form, as a check on the check
        closed = alpha * (
            ka * (1 - q**slices) / (1 - q) + (1 - ka) * g * (1 - q ** (2 * slices)) / (1 - q**2)
        )
        assert expected_lin[0] == pytest.approx(closed * c[0])
        got = img[8:24, 8:24, :3].reshape(-1, 3).astype(int)
        assert np.abs(got - to8(expected_lin)).max() <= 1, pre
        # and the shadow matters: clearly darker than unshadowed
        unshadowed = to8(c * (1 - q**slices))
        assert (unshadowed - to8(expected_lin)).min() >= 10


# -- a block's shadow falls exactly where it is projected ----------------------------------------


def _floor_and_block(with_block: bool) -> Volume:
    a = np.zeros((64, 64, 64), np.float32)
    a[4:8] = 0.5  # floor: z voxels 4..7 over the whole x, y
    if with_block:
        a[16:28, 24:40, 24:40] = 1.0  # block: z 16..27, y 24..39, x 24..39
    return Volume(a, window=(0.0, 1.0))


FLOOR_TF = TransferFunction(
    color=((0, 1, 1, 1), (1, 1, 1, 1)),
    opacity=((0.0, 0.0), (0.2, 0.0), (0.5, 0.9), (0.75, 1.0), (1.0, 1.0)),
)


def block_shadow_regions() -> tuple[np.ndarray, np.ndarray]:
    """The 64 x 64 top view of :func:`_floor_and_block` lit along (1, 0, -1): the pixels of
    the block's shadow's core on the floor and of the floor that no shadow reaches (both
    outside the block, grown by a margin)."""
    # pixel centres in world units; row 0 is +y
    c = (np.arange(64) + 0.5) / 64 - 0.5
    x = c[None, :].repeat(64, 0)
    y = c[::-1, None].repeat(64, 1)
    v = 1 / 64  # voxel size
    # A floor sample at height z_f (voxels 4..8 face the light) is shadowed when its ray towards
    # the light, -wl = (-1, 0, 1), crosses the block (z 16..28): when x - (z_b - z_f) * v lies
    # in the block's x range for some z_b. Fully shadowed for every z_f: x in
    # [x0 + 12 v, x1 + 20 v]; fully lit for every z_f: x < x0 + 8 v or x > x1 + 24 v.
    x0, x1, y0, y1 = 24 * v - 0.5, 40 * v - 0.5, 24 * v - 0.5, 40 * v - 0.5
    m = 2.5 * v  # margin for trilinear ramps and slice spacing
    in_block = (np.abs(x) < x1 + m) & (np.abs(y) < y1 + m)
    shadow_core = (
        ~in_block & (x > x0 + 12 * v + m) & (x < x1 + 20 * v - m) & (y > y0 + m) & (y < y1 - m)
    )
    outside = ~in_block & (
        (x < x0 + 8 * v - m) | (x > x1 + 24 * v + m) | (y < y0 - m) | (y > y1 + m)
    )
    return shadow_core, outside


@pytest.mark.parametrize("method,n", SHADOWED)
def test_block_shadow_exactly_where_projected(make_renderer, method, n):
    ka = 0.3
    r = make_renderer((64, 64))
    cam = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right, y up
    light = DirectionalLight(direction=(1.0, 0.0, -1.0), ambient=ka, space="world")
    kw = dict(
        tf=FLOOR_TF,
        camera=cam,
        light=light,
        method=method,
        slices_per_pass=n,
        slices=192,
        background=(0, 0, 0),
        light_size=256,
    )
    with_block = r.render(_floor_and_block(True), **kw)[..., :3].astype(int)
    floor_only = r.render(_floor_and_block(False), **kw)[..., :3].astype(int)
    floor_unlit = r.render(_floor_and_block(False), **{**kw, "shadows": False})[..., :3]

    shadow_core, outside = block_shadow_regions()
    assert shadow_core.sum() > 100 and outside.sum() > 2000

    # nowhere else: outside the block and its shadow the floor is as without the block
    assert np.abs(with_block[outside] - floor_only[outside]).max() <= 1
    # where the shadow falls the block is opaque (T = 0): only ambient light, ka * unshadowed
    expected = to8(ka * srgb_to_linear(floor_unlit[shadow_core] / 255.0))
    assert np.abs(with_block[shadow_core] - expected).max() <= 2
    assert (floor_only[shadow_core] - with_block[shadow_core]).min() >= 40


# -- orthographic maximum intensity projection ---------------------------------------------------


def test_mip_equals_numpy_max(make_renderer, rng):
    a = rng.integers(0, 256, size=(24, 40, 48), dtype=np.uint8)  # nz, ny, nx
    vol = Volume(a, window=(0, 255))
    gray = TransferFunction(color=((0, 0, 0, 0), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))
    ext = vol.extents
    # along -z: image (x right, y up) is a.max(axis=0) flipped vertically
    r = make_renderer((48, 40))
    img = r.render(
        vol,
        tf=gray,
        method="mip",
        slices=24,
        camera=fit_ortho(ext, ext[1] / 2, azimuth=0, elevation=0),
    )
    expected = a.max(axis=0)[::-1]
    assert np.abs(img[..., 0].astype(int) - expected).max() <= 1
    assert np.mean(img[..., 0] == expected) > 0.99
    # along -x (eye at +x): image right is -z, up is y
    r2 = make_renderer((24, 40))
    img = r2.render(
        vol,
        tf=gray,
        method="mip",
        slices=48,
        camera=fit_ortho(ext, ext[1] / 2, azimuth=90, elevation=0),
    )
    expected = a.max(axis=2).T[::-1, ::-1]  # rows: y from the top; columns: z descending
    assert np.abs(img[..., 0].astype(int) - expected).max() <= 1


@pytest.mark.parametrize("alpha", [0.4, 0.1])
def test_mip_composites_over_the_background(make_renderer, alpha):
    """Columns of value 1, 0.5 and 0 seen along z: the transfer colour over the background
    with opacity alpha(s) / max alpha (1, 0.5, 0), whatever the opacities' scale; where the
    largest value is transparent the background shows exactly (not the box in black)."""
    a = np.zeros((24, 40, 48), np.float32)
    a[:, :, :16] = 1.0
    a[:, :, 16:32] = 0.5
    vol = Volume(a, window=(0.0, 1.0))
    rgb, bg = (0.9, 0.3, 0.1), (0.2, 0.4, 0.6)
    tf = TransferFunction(color=((0, *rgb), (1, *rgb)), opacity=((0, 0), (1, alpha)))
    ext = vol.extents
    r = make_renderer((48, 40))
    img = r.render(
        vol,
        tf=tf,
        method="mip",
        slices=24,
        background=bg,
        camera=fit_ortho(ext, ext[1] / 2, azimuth=0, elevation=0),
    )[..., :3].astype(int)
    c, b = srgb_to_linear(rgb), srgb_to_linear(bg)
    for cols, expected in (
        (slice(2, 14), to8(c)),
        (slice(18, 30), to8(0.5 * c + 0.5 * b)),
        (slice(34, 46), to8(b)),
    ):
        block = img[:, cols].reshape(-1, 3)
        assert np.abs(block - expected).max() <= 1, (cols, expected, block.min(0), block.max(0))
    assert np.array_equal(img[:, 34:46].reshape(-1, 3), np.broadcast_to(to8(b), (40 * 12, 3)))


# -- MSPP equals half-angle ------------------------------------------------------------------


def _synthetic() -> Volume:
    z, y, x = np.mgrid[0:48, 0:40, 0:56].astype(np.float32)
    blob = np.exp(-(((x - 28) / 14) ** 2 + ((y - 20) / 10) ** 2 + ((z - 24) / 12) ** 2))
    ball = ((x - 18) ** 2 + (y - 26) ** 2 + (z - 30) ** 2 < 36).astype(np.float32)
    return Volume(0.6 * blob + ball, spacing=(1.0, 1.2, 0.9))


SYN_TF = TransferFunction(
    color=((0, 0.2, 0.5, 1.0), (0.5, 1.0, 0.8, 0.4), (1, 1, 1, 1)),
    opacity=((0, 0), (0.15, 0.0), (0.5, 0.08), (0.9, 0.6), (1.0, 1.0)),
)
LIGHTS = {
    "front-to-back": DirectionalLight(direction=(1, -1, -1)),
    "back-to-front": DirectionalLight(direction=(0.4, -0.3, 1.0)),
}


def synthetic_scene(light) -> dict:
    """The render keywords the equivalence tests share: the synthetic volume's transfer
    function, an oblique camera, ``light``, 96 slices and a 96^2 light buffer."""
    return dict(
        tf=SYN_TF,
        camera=Camera(azimuth=35, elevation=25),
        light=light,
        slices=96,
        light_size=96,
        background=(0.1, 0.1, 0.1),
    )


@pytest.mark.parametrize("lighting", list(LIGHTS))
def test_mspp_equals_half_angle_synthetic(make_renderer, lighting):
    vol, r = _synthetic(), make_renderer((96, 80))
    kw = synthetic_scene(LIGHTS[lighting])
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in range(1, 9):
        img = r.render(vol, method="mspp", slices_per_pass=n, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, f"n={n}"
    dark = r.render(vol, method="half-angle", **{**kw, "shadows": False}).astype(int)
    assert (dark - ref)[..., :3].max() >= 20  # the shadows are really there


def test_mspp_unshadowed_takes_more_slices_per_pass_than_targets(make_renderer):
    # Without shadows MSPP's group is one eye-pass draw call and needs no colour attachment per
    # slice: n may exceed GL_MAX_COLOR_ATTACHMENTS (the paper's Table 1 runs n = 16).
    vol, r = _synthetic(), make_renderer((64, 56))
    kw = dict(tf=SYN_TF, camera=Camera(azimuth=35, elevation=25), slices=80, shadows=False)
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in (r.max_targets + 1, 16, 64):
        img = r.render(vol, method="mspp", slices_per_pass=n, **kw).astype(int)
        assert np.abs(img - ref).max() == 0, f"n={n}"
        assert r.stats.passes == math.ceil(80 / n) + 1
    with pytest.raises(mspp.InputError, match=r"1\.\.64 slices per pass without shadows"):
        mspp.methods.METHODS["mspp"].check(65, r.max_targets, shadows=False)
    with pytest.raises(mspp.InputError, match="on this GPU"):
        r.render(vol, method="mspp", slices_per_pass=r.max_targets + 1, **{**kw, "shadows": True})


def test_mspp_equals_half_angle_engine(make_renderer, datasets):
    vol = mspp.load(datasets / "engine.nrrd")
    r = make_renderer((128, 128))
    kw = dict(tf="engine", slices=128, light_size=128)
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for n in range(1, 9):
        img = r.render(vol, method="mspp", slices_per_pass=n, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, f"n={n}"


# -- statistics, precision, resources ----------------------------------------------------------


@pytest.mark.parametrize(
    "method,n,shadows,passes,draws",
    [
        ("view-aligned", 1, True, 2, 2),
        ("half-angle", 1, True, 2 * 50 + 1, 2 * 50 + 1),
        ("half-angle", 1, False, 50 + 1, 50 + 1),
        ("mspp", 4, True, 3 * 13 + 1, 3 * 13 + 1),
        ("mspp", 8, True, 3 * 7 + 1, 3 * 7 + 1),
        ("mspp", 4, False, 13 + 1, 13 + 1),
    ],
)
def test_frame_statistics(make_renderer, method, n, shadows, passes, draws):
    vol = _synthetic()
    r = make_renderer((32, 32))
    r.render(vol, tf=SYN_TF, method=method, slices=50, slices_per_pass=n, shadows=shadows)
    s = r.stats
    assert (s.passes, s.draw_calls) == (passes, draws)
    assert s.slices == 50 and s.method == method
    # half-angle with shadows switches target at every pass; without, it stays on the eye buffer
    if method == "half-angle" and not shadows:
        assert s.target_switches == 2
    if shadows and method != "view-aligned":
        assert s.target_switches == passes
    assert (s.gpu_ms >= 0 or np.isnan(s.gpu_ms)) and s.wall_ms > 0


def test_gpu_time_beyond_32_bits_is_kept_and_llvmpipes_first_answer_is_not():
    """gpu_time_ms: a result of 2**32 ns (4.3 s) or more is a time (moderngl's 32-bit read
    saturated it, which dropped long frames from the benchmarks); one longer than the wall time
    around it, or a saturated 32-bit read, is not (llvmpipe's first timed frame)."""
    from mspp.renderer import gpu_time_ms

    assert gpu_time_ms(5_000_000_000, 6.0) == 5000.0
    assert gpu_time_ms(1_500_000, 0.01) == 1.5
    for ns, wall in ((2**32 - 1, 10.0), (44_221_740_394_843, 0.01), (-1, 1.0), (2_000_000, 0.001)):
        assert np.isnan(gpu_time_ms(ns, wall)), (ns, wall)


def test_frame_gpu_time_is_read_in_64_bits_on_egl(make_renderer):
    """The renderer's own EGL context times frames with a 64-bit query (egl.TimeQuery), and a
    frame's GPU time, after the context's first, lies within its wall time."""
    from mspp.gpu import egl

    r = make_renderer((32, 32))
    assert isinstance(r._query, egl.TimeQuery)
    vol = _synthetic()
    for _ in range(3):
        r.render(vol, tf=SYN_TF, slices=40)
    assert 0 < r.stats.gpu_ms <= r.stats.wall_ms


@pytest.mark.parametrize(
    "method,n,shadows,light_targets",
    [
        ("view-aligned", 1, True, 0),
        ("half-angle", 1, True, 1),
        ("half-angle", 1, False, 0),
        ("mspp", 6, True, 7),
        ("mspp", 2, True, 3),
        ("mspp", 16, False, 0),
    ],
)
def test_buffer_bytes_are_the_frames_targets(make_renderer, method, n, shadows, light_targets):
    r = make_renderer((40, 30))
    # an earlier frame with more light buffers must not count in this one's memory
    r.render(_synthetic(), tf=SYN_TF, method="mspp", slices_per_pass=8, slices=20, light_size=48)
    r.render(
        _synthetic(),
        tf=SYN_TF,
        method=method,
        slices_per_pass=n,
        shadows=shadows,
        slices=20,
        light_size=48,
    )
    assert r.stats.buffer_bytes == 40 * 30 * (16 + 4) + light_targets * 48 * 48 * 4


@pytest.mark.parametrize("method,n", EQUAL_TO_HALF_ANGLE)
def test_float16_buffers_close_to_float32(make_renderer, method, n):
    vol, r = _synthetic(), make_renderer((64, 64))
    kw = dict(tf=SYN_TF, slices=128, light_size=64, method=method, slices_per_pass=n)
    a = r.render(vol, **kw).astype(int)
    b = r.render(vol, precision="float16", **kw).astype(int)
    diff = np.abs(a - b).max()
    assert 0 < diff <= 8  # measured 2..3/255 here; rounding accumulates over the blends


def test_renderer_reuses_resources(make_renderer):
    vol, r = _synthetic(), make_renderer((32, 32))
    r.slice_cut = "cpu"  # polygons and covers from NumPy, in vertex buffers, on any driver
    r.render(vol, tf=SYN_TF, slices=20)
    pool = r.executor.pool
    tex, vbo, progs = (
        r.executor.textures["volume"],
        pool.get_buffer("slices"),
        dict(r.executor._programs),
    )
    for az in (10, 50, 90):
        r.render(vol, tf=SYN_TF, slices=20, camera=Camera(azimuth=az))
    assert r.executor.textures["volume"] is tex and pool.get_buffer("slices") is vbo
    assert r.executor._programs == progs


def test_shadows_darken(make_renderer, datasets):
    vol = mspp.load(datasets / "engine.nrrd")
    r = make_renderer((96, 96))
    on = r.render(vol, tf="engine", slices=96, light_size=96)
    off = r.render(vol, tf="engine", slices=96, light_size=96, shadows=False)
    assert off[..., :3].mean() > on[..., :3].mean() + 2


def test_bad_render_arguments(make_renderer):
    r = make_renderer((16, 16))
    vol = _synthetic()
    with pytest.raises(mspp.InputError, match="slices per pass"):
        r.render(vol, method="mspp", slices_per_pass=9)
    with pytest.raises(mspp.InputError, match="unknown method"):
        r.render(vol, method="raycast")
    with pytest.raises(mspp.InputError, match="slices"):
        r.render(vol, slices=0)
    with pytest.raises(mspp.InputError, match="must be 3-D"):
        r.render(np.zeros((4, 4)))
    with pytest.raises(mspp.InputError, match=r"mspp\.load"):
        r.render("engine.nrrd")
    with pytest.raises(mspp.InputError, match="real number type"):
        r.render(np.zeros((4, 4, 4), complex))


# what the slice cuts and the covers are compared over: a point light, a crop and a clip plane,
# translucency, an orthographic camera, surfaces
CUT_EXTRAS = (
    {},
    {"shadows": False},
    {"light": mspp.PointLight(position=(1.2, 1.4, 1.6), space="world")},
    {"crop": (0.1, 0.9, 0.0, 0.8, 0.2, 1.0), "clip_planes": [(1, 1, 0, 0.05)]},
    {"illumination": mspp.Illumination(translucency=0.5)},
    {"camera": Camera(azimuth=90, elevation=0, projection="orthographic")},
    {"ground": True},
)


@pytest.mark.parametrize(
    ("method", "n"), [("view-aligned", None), ("mip", None), ("half-angle", None), ("mspp", 4)]
)
def test_slices_cut_in_the_vertex_shader_give_the_cpu_image(make_renderer, is_llvmpipe, method, n):
    """Renderer.slice_cut "gpu" (slice.vert cuts each plane) and "cpu" (NumPy cuts them, the
    vertex buffer of before): the same triangles, so the same image bit for bit, also with a
    point light, a crop and a clip plane, surfaces, translucency and an orthographic camera;
    "auto" takes the CPU on llvmpipe."""
    vol = _synthetic()
    gpu, cpu = make_renderer((72, 56)), make_renderer((72, 56))
    assert cpu.slice_cut == "auto"
    assert cpu.plan(vol, tf=SYN_TF, method=method).frame.stack.cut != is_llvmpipe
    gpu.slice_cut, cpu.slice_cut = "gpu", "cpu"
    base = {**synthetic_scene(LIGHTS["front-to-back"]), "slices": 61, "light_size": 40}
    if n is not None:
        base["slices_per_pass"] = n
    for extra in CUT_EXTRAS:
        kw = {**base, **extra}
        pa, pb = gpu.plan(vol, method=method, **kw), cpu.plan(vol, method=method, **kw)
        assert pa.frame.stack.cut and not pb.frame.stack.cut, extra
        np.testing.assert_array_equal(gpu.execute(pa), cpu.execute(pb), err_msg=str(extra))
    with pytest.raises(mspp.InputError, match="slice_cut"):
        gpu.slice_cut = "vertex"


def test_fused_covers_made_on_the_gpu_give_the_cpu_image(make_renderer):
    """Fused MSPP's covers from slab.geom, once per group ("gpu", and "auto" on every driver,
    llvmpipe included) and from NumPy's hulls ("cpu"): the same image bit for bit, also with a
    point light, a crop and a clip plane, surfaces (their transmittance read at the light
    covers' texels), translucency (the light pass then covers the whole buffer) and an
    orthographic camera."""
    vol = _synthetic()
    gpu, cpu = make_renderer((72, 56)), make_renderer((72, 56))
    assert gpu.slice_cut == "auto"
    cpu.slice_cut = "cpu"
    base = {**synthetic_scene(LIGHTS["front-to-back"]), "slices": 61, "light_size": 40}
    base["slices_per_pass"] = 8
    for extra in CUT_EXTRAS:
        kw = {**base, **extra}
        pa, pb = gpu.plan(vol, method="mspp-fused", **kw), cpu.plan(vol, method="mspp-fused", **kw)
        assert pa.frame.stack.cut and "covers" not in pa.vertices, extra
        assert not pb.frame.stack.cut and "covers" in pb.vertices, extra
        np.testing.assert_array_equal(gpu.execute(pa), cpu.execute(pb), err_msg=str(extra))
