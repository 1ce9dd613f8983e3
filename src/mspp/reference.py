"""A NumPy reference of half-angle slicing with volume shadows (ALGORITHMS.md §4).

This is the test oracle for the GPU ``half-angle`` method: it takes the same slices and the same
samples and does the same arithmetic, one slice at a time, vectorised over pixels and light
texels. Instead of rasterising slice polygons it intersects each pixel's ray (and each light
texel's line along ``wl``) with the slice plane and keeps the points inside the box, which is
what the rasteriser's coverage of the plane/box polygon amounts to. Filtering mirrors GL: the
volume is trilinear with texel centres at ``(i + 0.5) / n`` and clamp-to-edge, the transfer
function is a 256-entry table read linearly at its texel centres, and the light buffer is read
bilinearly. Only meant for small sizes (tens of slices, images of a few thousand pixels).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import preintegration
from .errors import InputError
from .geometry import half_angle_stack, light_matrix
from .scene import (
    Camera,
    DirectionalLight,
    TransferFunction,
    Volume,
    linear_to_srgb,
    srgb_to_linear,
)

__all__ = ["render_half_angle"]


def _sample_s(volume: Volume, t: np.ndarray) -> np.ndarray:
    """``s`` at texture coordinates ``t`` (M, 3): trilinear like GL_LINEAR with clamp-to-edge."""
    data = volume.data
    dims = np.asarray(volume.dims)
    g = t * dims - 0.5  # texel centres sit at (i + 0.5) / n
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    lo, hi = volume.effective_window
    v = np.zeros(len(t))
    for corner in range(8):
        bits = (corner >> np.arange(3)) & 1
        idx = np.clip(i0 + bits, 0, dims - 1)
        w = np.prod(np.where(bits, f, 1.0 - f), axis=1)
        x = data[idx[:, 2], idx[:, 1], idx[:, 0]].astype(np.float64)
        # The upload replaces non-finite voxels by the window's low end (targets.plan_upload).
        v += w * np.where(np.isfinite(x), x, lo)
    # The window map is affine, so interpolating values then mapping equals the GPU's
    # interpolating texels then mapping; the clamp comes after, as in common.glsl.
    return np.clip((v - lo) / (hi - lo), 0.0, 1.0)


def _transfer(lut: np.ndarray, s: np.ndarray) -> np.ndarray:
    """RGBA of the table at ``s``: linear between entries ``floor(255 s)`` and the next."""
    x = s * (len(lut) - 1)
    i0 = np.clip(np.floor(x).astype(np.int64), 0, len(lut) - 1)
    i1 = np.minimum(i0 + 1, len(lut) - 1)
    f = (x - i0)[:, None]
    return (1.0 - f) * lut[i0] + f * lut[i1]


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``img[row, col]`` read at ``uv`` (M, 2) with GL_LINEAR and clamp-to-edge."""
    size = np.array(img.shape[::-1])  # (width, height)
    g = uv * size - 0.5
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    a0, a1 = np.clip(i0, 0, size - 1), np.clip(i0 + 1, 0, size - 1)
    top = (1 - f[:, 0]) * img[a0[:, 1], a0[:, 0]] + f[:, 0] * img[a0[:, 1], a1[:, 0]]
    bot = (1 - f[:, 0]) * img[a1[:, 1], a0[:, 0]] + f[:, 0] * img[a1[:, 1], a1[:, 0]]
    return (1 - f[:, 1]) * top + f[:, 1] * bot


def _unproject(inv: np.ndarray, x: np.ndarray, y: np.ndarray, z: float) -> np.ndarray:
    """World points (M, 3) of NDC ``(x, y, z)`` through the inverse of a clip matrix."""
    ndc = np.stack([x, y, np.full_like(x, z), np.ones_like(x)], axis=1)
    p = ndc @ inv.T
    return p[:, :3] / p[:, 3:]


def _texel_centres(w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """NDC of pixel centres, flattened row by row with row 0 at NDC y = -1 (GL's bottom)."""
    x = (np.arange(w) + 0.5) / w * 2 - 1
    y = (np.arange(h) + 0.5) / h * 2 - 1
    xx, yy = np.meshgrid(x, y)
    return xx.ravel(), yy.ravel()


def _hits(origin, direction, h, d, half):
    """Points where lines ``origin + t * direction`` cross plane ``dot(h, x) = d``, and a mask
    of those inside the box (the fragments the slice polygon covers)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (d - origin @ h) / (direction @ h)
    p = origin + t[:, None] * direction
    return p, np.isfinite(t) & np.all(np.abs(p) <= half, axis=1)


def render_half_angle(
    volume: Volume,
    *,
    tf: TransferFunction | str,
    camera: Camera,
    light: DirectionalLight,
    slices: int,
    light_size: int,
    size: Sequence[int],
    background: Sequence[float],
    shadows: bool = True,
    preintegrate: bool = True,
) -> np.ndarray:
    """Render ``volume`` by half-angle slicing with volume shadows, in NumPy (ALGORITHMS.md §4).

    Parameters
    ----------
    volume : Volume
        The data, its spacing and value window.
    tf : TransferFunction or str
        Transfer function or preset name.
    camera : Camera
        The eye; perspective or orthographic.
    light : DirectionalLight
        The light (direction, colour, ambient fraction).
    slices : int
        Number of half-angle slices ``N``.
    light_size : int
        Light buffer resolution ``R`` (``R x R`` texels).
    size : tuple of int
        Image size ``(W, H)``.
    background : tuple of float
        sRGB background colour.
    shadows : bool
        When False, ``T = 1`` everywhere (the light buffer is neither written nor read).
    preintegrate : bool
        Classify each sample's slab to the next plane along its ray by the pre-integration
        table (ALGORITHMS.md §8), as the renderer does by default; False point-samples.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 4)`` uint8 sRGB image with alpha 255, row 0 at the top, like
        :meth:`mspp.Renderer.render`.
    """
    if not isinstance(light, DirectionalLight):
        raise InputError("the NumPy reference models a DirectionalLight only")
    tf = TransferFunction.preset(tf) if isinstance(tf, str) else tf
    lut = tf.lut().astype(np.float64)
    w, h = (int(v) for v in size)
    extents = volume.extents
    half = 0.5 * extents
    wv = camera.view_direction()
    wl = light.world_direction(camera)
    stack = half_angle_stack(wv, wl, extents, slices)
    hn = stack.normal
    # Path length through one slab along each direction (ALGORITHMS.md §4), in reference steps.
    eye_exp = stack.spacing / max(abs(float(wv @ hn)), 1e-6) / volume.reference_step
    light_exp = stack.spacing / max(abs(float(wl @ hn)), 1e-6) / volume.reference_step
    light_col = srgb_to_linear(light.color)
    ka = light.ambient

    # Eye rays through pixel centres: unprojecting the near and far planes works for both
    # projections. The GPU's read-back is flipped, so flip rows at the end.
    eye_vp = camera.projection_matrix(extents, w / h) @ camera.view_matrix(extents)
    inv = np.linalg.inv(eye_vp)
    x, y = _texel_centres(w, h)
    near = _unproject(inv, x, y, -1.0)
    ray = _unproject(inv, x, y, 1.0) - near

    # Light texels: orthographic along wl, so each texel centre is a line parallel to wl.
    light_vp = light_matrix(wl, extents)
    lx, ly = _texel_centres(light_size, light_size)
    l_origin = _unproject(np.linalg.inv(light_vp), lx, ly, 0.0)
    l_dir = np.broadcast_to(wl, l_origin.shape)
    trans = np.ones(light_size * light_size)  # T, cleared to full transmittance

    dist = stack.distances
    d_step = float(dist[1] - dist[0]) if len(dist) > 1 else 0.0

    def segments(origin, direction, d, first: bool):
        """Per line, where it crosses the plane at offset ``d``, the segment its sample
        classifies (``p + u along``, u in [0, 1]: the slab to the next plane in processing
        order, and for the first plane, ``first``, the slab's length before it too) and the part
        ``[u0, u1]`` of it inside the box; a mask of the lines with a sample (point-sampled:
        the plane point is inside; pre-integrated: a part of the segment is, clip.glsl's
        sample_segment)."""
        p, inside = _hits(origin, direction, hn, d, half)
        with np.errstate(divide="ignore", invalid="ignore"):
            along = direction * (d_step / (direction @ hn))[:, None]  # to the next plane
        if not preintegrate:
            return p, along, np.zeros(len(p)), np.ones(len(p)), inside
        if first:
            p, along = p - along, 2.0 * along
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (-half - p) / along, (half - p) / along
        a = np.where(np.isfinite(a), a, -np.inf)
        b = np.where(np.isfinite(b), b, np.inf)
        u0 = np.maximum(np.minimum(a, b).max(axis=1), 0.0)
        u1 = np.minimum(np.maximum(a, b).min(axis=1), 1.0)
        flat = np.abs(along) < 1e-12  # parallel to a face: inside its slab or not at all
        outside = np.any(flat & (np.abs(p) > half), axis=1)
        keep = np.all(np.isfinite(p), axis=1) & (u0 < u1) & ~outside
        if first:
            u0, u1 = 2.0 * u0, 2.0 * u1  # in slab lengths
            along = 0.5 * along
        return p, along, u0, u1, keep

    def classify(p, along, u0, u1, exponent: float) -> tuple[np.ndarray, np.ndarray]:
        """RGB and opacity of the samples at ``p`` (pre-integrated: of the part ``[u0, u1]``
        of their slabs ``p + u along``, ``classify_slab`` in common.glsl), and where each
        slab's extinction lies (``p`` point-sampled)."""
        if not preintegrate:
            rgba = _transfer(lut, _sample_s(volume, p / extents + 0.5))
            rgba[:, 3] = 1.0 - np.maximum(1.0 - rgba[:, 3], 0.0) ** exponent
            return rgba, p
        sf, sm, sb = (
            _sample_s(volume, (p + u[:, None] * along) / extents + 0.5)
            for u in (u0, 0.5 * (u0 + u1), u1)
        )
        rgba, centre = preintegration.split_slab(lut, sf, sm, sb, exponent * (u1 - u0))
        u = u0 + centre * (u1 - u0)
        return rgba, p + u[:, None] * along

    acc_c = np.zeros((w * h, 3))
    acc_a = np.zeros(w * h)
    for k, d in enumerate(dist):  # processing order: nearest the light first
        # 1. Eye pass: shade this slice with T as the previous slices left it.
        p, along, u0, u1, inside = segments(near, ray, d, k == 0)
        rgba, at = classify(p[inside], along[inside], u0[inside], u1[inside], eye_exp)
        a = rgba[:, 3]
        if shadows:  # the light through the plane, on the ray through the slab's extinction
            uv = (at @ light_vp[:2, :3].T + light_vp[:2, 3]) * 0.5 + 0.5
            t_light = _bilinear(trans.reshape(light_size, light_size), uv)
            if preintegrate:  # and the slab's own shadow
                t_light *= preintegration.self_shadow(a, light_exp / eye_exp)
        else:
            t_light = np.ones(len(a))
        col = rgba[:, :3] * light_col * (ka + (1.0 - ka) * t_light)[..., None]
        col *= a[:, None]  # premultiplied, as eye.frag emits it
        if stack.front_to_back:  # "under"
            acc_c[inside] += (1.0 - acc_a[inside])[:, None] * col
            acc_a[inside] += (1.0 - acc_a[inside]) * a
        else:  # "over"
            acc_c[inside] = col + (1.0 - a)[:, None] * acc_c[inside]
            acc_a[inside] = a + (1.0 - a) * acc_a[inside]
        # 2. Light pass: attenuate T by this slice for the light-path step.
        if shadows:
            q, l_along, v0, v1, lit = segments(l_origin, l_dir, d, k == 0)
            rgba, _ = classify(q[lit], l_along[lit], v0[lit], v1[lit], light_exp)
            trans[lit] *= 1.0 - rgba[:, 3]

    final = acc_c + (1.0 - acc_a)[:, None] * srgb_to_linear(background)
    rgb = np.round(linear_to_srgb(final) * 255.0).astype(np.uint8)
    image = np.full((h, w, 4), 255, dtype=np.uint8)
    image[..., :3] = rgb.reshape(h, w, 3)[::-1]
    return image
