"""Translucency you can see (ALGORITHMS.md §6, "Strength"): the penumbra of an opaque plate's
shadow, measured on the GPU, against the closed form of :func:`mspp.planner.penumbra_width`,
at two light-buffer sizes and two slice counts (the blur is set in world units, so neither may
change it), for every shadowed method (MSPP and fused MSPP blur once per group: their closed
form counts the group carries instead of the slices).

The scene: a 64^3 box holding an opaque plate (z voxels 44..47 over x < 0), the light straight
down (-z). The receiver is the bottom of the box: the final light buffer, read back
(``Renderer.light_buffer``), is the transmittance there; a second scene adds an opaque floor
slab (z voxels 4..7) and measures the penumbra on it in the image.
"""

from __future__ import annotations

import numpy as np
import pytest

from mspp import DirectionalLight, Illumination, TransferFunction, Volume
from mspp.geometry import light_matrix, light_texel_size
from mspp.planner import penumbra_width
from mspp.scene import srgb_to_linear

from .test_render import SHADOWED, fit_ortho

N = 64
PLATE = (44, 48)  # z voxels of the plate (x < 0)
DOWN = np.array([0.0, 0.0, -1.0])
LIGHT = DirectionalLight(direction=tuple(DOWN), ambient=0.0, space="world")
TOP = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right
OPAQUE = TransferFunction(
    color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0), (0.4, 0), (0.6, 1), (1, 1))
)
LIGHT_SIZES = (96, 256)
SLICES = (64, 192)  # multiples of 16: every group of every method is full
# relative, measured against the closed form (worst seen: 6% point-sampled, 11% pre-integrated:
# fused n = 16 at 64 slices, light 96, F = 0.5, where the pre-integrated slabs on the plate's
# edge widen the start of the penumbra)
TOLERANCE = 0.13


def _scene(floor: bool) -> Volume:
    a = np.zeros((N, N, N), np.float32)
    a[PLATE[0] : PLATE[1], :, : N // 2] = 1.0
    if floor:
        a[4:8] = 1.0
    return Volume(a, window=(0.0, 1.0))


def _edge_width(profile: np.ndarray, u: np.ndarray) -> float:
    """The 10-90% width of a rising edge ``profile`` over positions ``u``."""
    return float(np.interp(0.9, profile, u) - np.interp(0.1, profile, u))


def _light_buffer_width(r, plan_kw: dict) -> tuple[float, float]:
    """The penumbra's 10-90% width on the box's bottom (world units), and the light path over
    which the frame's blurs spread it (the closed form's distance)."""
    vol = _scene(False)
    plan = r.plan(vol, **plan_kw)
    r.execute(plan)
    t = r.light_buffer()
    size = t.shape[0]
    profile = t[size // 2 - 8 : size // 2 + 8].mean(axis=0)  # rows: the edge runs along y
    if profile[0] > profile[-1]:
        profile = profile[::-1]
    texel = light_texel_size(light_matrix(DOWN, vol.extents), size)
    u = (np.arange(size) + 0.5 - size / 2) * texel
    keep = np.abs(u) < 0.3  # away from the box's sides, where light from outside leaks in
    f = plan.frame
    # the last plane inside the plate (planes in light order: top first), and the carries of
    # the light buffer after it, each a blur over one slice (half-angle) or one group
    z = -f.stack.distances  # h = -z: plane positions along z
    last = int(np.nonzero(z >= PLATE[0] / N - 0.5)[0].max())
    step = f.stack.spacing  # light straight down: the light step is the plane spacing
    if f.n > 1:
        carries = len(f.groups) - 1 - last // f.n
        path = carries * f.n * step
    else:
        path = (f.stack.count - 1 - last) * step
    return _edge_width(profile[keep], u[keep]), path


@pytest.mark.parametrize("method,n", SHADOWED)
def test_penumbra_follows_the_closed_form_at_any_light_size_and_slice_count(
    make_renderer, method, n
):
    r = make_renderer((16, 16))
    geometric = (PLATE[0]) / N  # from the plate's bottom to the receiver
    for light_size in LIGHT_SIZES:
        for slices in SLICES:
            widths = []
            for f in (0.0, 0.5, 1.0):
                kw = dict(
                    tf=OPAQUE,
                    camera=TOP,
                    light=LIGHT,
                    method=method,
                    slices_per_pass=n,
                    slices=slices,
                    light_size=light_size,
                    illumination=Illumination(translucency=f),
                )
                width, path = _light_buffer_width(r, kw)
                widths.append(width)
                case = (method, light_size, slices, f, width, path)
                if f == 0:
                    assert width < 2.0 / N, case  # hard: within the plate's edge voxel
                    continue
                expected = float(penumbra_width(f, path))
                assert abs(width - expected) <= TOLERANCE * expected, (*case, expected)
            # at translucency 1 at least a 14-degree cone's width, 0.25 D
            assert widths[2] >= 0.25 * geometric, (method, widths)
            assert widths[0] < widths[1] < widths[2], (method, widths)


def test_penumbra_on_the_floor_in_the_image(make_renderer):
    """What a user sees: the floor under the plate's edge, seen from above (the plate hides the
    half of the penumbra under it: the visible half rises from T = 0.5 at the edge, x = 0, to
    0.9 at 1.2816 sigma, half the 10-90% width)."""
    w = 128
    r = make_renderer((w, w))
    x = (np.arange(w) + 0.5) / w - 0.5
    lin = srgb_to_linear(np.arange(256) / 255.0)
    geometric = (PLATE[0] - 8) / N  # plate bottom to floor top
    widths = []
    for f in (0.0, 0.5, 1.0):
        img = r.render(
            _scene(True),
            tf=OPAQUE,
            camera=TOP,
            light=LIGHT,
            method="half-angle",
            slices=N,
            light_size=128,
            background=(0, 0, 0),
            illumination=Illumination(translucency=f),
        )
        t = lin[img[w // 2 - 16 : w // 2 + 16, :, 0]].mean(axis=0)
        t /= t[-8:].mean()
        right = x > 1.0 / N
        widths.append(2.0 * float(np.interp(0.9, t[right], x[right])))
    # the floor reads the light a slice or two into the slab: a little wider than the closed
    # form at the slab's top (measured +14% at F = 1), never narrower
    for f, width in zip((0.5, 1.0), widths[1:], strict=True):
        expected = float(penumbra_width(f, geometric))
        assert expected * 0.95 <= width <= expected * 1.25, (f, width, expected)
    assert widths[0] < 3.0 / N and widths[2] >= 0.25 * geometric, widths


def test_disk_radius_inverts_the_kernel_variance():
    """disk_radius interpolates a table of disk_variance: the table must increase, and the
    radius found must give the variance asked for, inside and beyond the table."""
    from mspp import planner

    table = planner._disk_variances()
    assert np.all(np.diff(table) > 0)
    for variance in (0.05, 0.7, 3.7, 50.0, 2000.0, 1e5):
        r = planner.disk_radius(variance)
        assert planner.disk_variance(r) == pytest.approx(variance, rel=1e-3)
    assert planner.disk_radius(0.0) == 0.0
