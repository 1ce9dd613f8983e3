"""Pre-integrated classification (ALGORITHMS.md §8; Engel, Kraus and Ertl 2001).

A slice samples the transfer function at one point per ray and plane; a thin feature of the
transfer function between two samples is missed, or aliases into rings. Pre-integration
classifies the slab between a sample and the same ray's crossing with the next plane instead:
from the scalars at its front and back, ``(sf, sb)``, it takes the slab's extinction and colour
as if the scalar varied linearly between them.

ALGORITHMS.md §8 describes a 2-D table over ``(sf, sb)``. Read bilinearly at 256 x 256 entries,
such a table misplaces a thin peak of the transfer function by up to an entry and biases the
extinction near its diagonal (measured: against a 4096-slice point-sampled image it converged to
56.6 dB and was worse than point sampling from 256 slices on with shadows). So this module
stores what the 2-D table is made from, the transfer function's running integrals (the 1-D
formulation of Lum, Wilson and Ma 2004), and the shaders form the slab's means from two reads:

- ``tau = -ln(1 - alpha0)`` per reference step, ``I(s)`` its integral from 0 to ``s``, and
  ``W(s)`` the integral of ``tau * colour``; the table holds ``(W, I)`` at ``s = i / (K - 1)``.
- The slab's mean extinction is ``(I(sb) - I(sf)) / (sb - sf)``, its opacity for a step of
  ``e`` reference steps ``1 - exp(-e * mean)`` (the opacity correction ``1 - (1 - alpha0)^e``
  where the scalar is constant), and its colour the extinction-weighted mean
  ``(W(sb) - W(sf)) / (I(sb) - I(sf))`` (self-attenuation of the slab's emission towards the
  eye inside it is left out, as in Engel et al.'s fast variant).
- Where ``|sb - sf| < EPSILON`` the difference quotient loses its digits; the slab is then
  point-sampled at the mean scalar (the exact limit, to within ``tau'' * EPSILON^2``).
- With shadows, a slab is lit by the light that crossed its plane, looked up where its
  extinction lies: at the fraction ``u`` of the slab at its extinction-weighted mean scalar,
  ``(M(sb) - M(sf)) / (I(sb) - I(sf))`` with ``M(s)`` the integral of ``s * tau``
  (:func:`centroid`); and its own material shades its far part from the light
  (:func:`self_shadow`). Without both, a thin shell of the transfer function crossed by few
  slices comes out in rings of light (the light of the slab's plane, not of its material) and
  too bright.

The table depends on the transfer function only, not on the step: one table serves the eye and
the light samples, and it is rebuilt (and uploaded) only when the transfer function changes.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "ALPHA_MAX",
    "EPSILON",
    "SIZE",
    "centroid",
    "self_shadow",
    "slab",
    "split_slab",
    "table",
    "texture",
]

ALPHA_MAX = 1.0 - 1e-6
"""Opacities above this count as this (``tau`` stays finite: about 13.8 per reference step)."""

EPSILON = 1e-3
"""Below this scalar difference a slab is point-sampled at its mean scalar."""

SIZE = 4096
"""Entries of the integral table (the 256-entry transfer function, 16 points per entry)."""


def table(lut: np.ndarray) -> np.ndarray:
    """The running integrals of a transfer function's lookup table.

    Parameters
    ----------
    lut : numpy.ndarray, shape (K, 4)
        Linear RGB and opacity per reference step at ``s = i / (K - 1)``, read linearly
        between entries (``TransferFunction.lut``).

    Returns
    -------
    numpy.ndarray, shape (SIZE, 4), float32, read-only
        ``(W_r, W_g, W_b, I)`` at ``s = i / (SIZE - 1)`` (module docstring), exact for the
        piecewise-linear opacity of the 1-D table up to the trapezoid rule on a grid 16 times
        finer than its entries. The last few tables are cached.
    """
    lut = np.ascontiguousarray(lut, dtype=np.float32)
    return _table(lut.tobytes(), lut.shape[0])


def _tau(alpha0: np.ndarray) -> np.ndarray:
    return -np.log1p(-np.clip(alpha0, 0.0, ALPHA_MAX))


@functools.lru_cache(maxsize=8)
def _table(data: bytes, k: int) -> np.ndarray:
    lut = np.frombuffer(data, dtype=np.float32).reshape(k, 4).astype(np.float64)
    fine_n = (SIZE - 1) * 16 + 1
    x = np.linspace(0.0, k - 1, fine_n)
    fine = np.stack([np.interp(x, np.arange(k), lut[:, c]) for c in range(4)], axis=1)
    tau = _tau(fine[:, 3])
    f = np.concatenate([tau[:, None] * fine[:, :3], tau[:, None]], axis=1)
    ds = 1.0 / (fine_n - 1)
    cum = np.concatenate([np.zeros((1, 4)), np.cumsum(0.5 * (f[1:] + f[:-1]) * ds, axis=0)])
    out = cum[::16].astype(np.float32)
    out.setflags(write=False)
    return out


def texture(lut: np.ndarray) -> np.ndarray:
    """What the shaders read, ``(2, SIZE, 4)`` float32: row 0 :func:`table`, row 1 ``M(s)``
    (the integral of ``s * tau``, for :func:`centroid`) in its first channel."""
    lut = np.ascontiguousarray(lut, dtype=np.float32)
    return _texture(lut.tobytes(), lut.shape[0])


@functools.lru_cache(maxsize=8)
def _texture(data: bytes, k: int) -> np.ndarray:
    lut = np.frombuffer(data, dtype=np.float32).reshape(k, 4).astype(np.float64)
    fine_n = (SIZE - 1) * 16 + 1
    x = np.linspace(0.0, 1.0, fine_n)
    alpha = np.interp(x * (k - 1), np.arange(k), lut[:, 3])
    f = x * _tau(alpha)
    ds = 1.0 / (fine_n - 1)
    moment = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * ds)])
    out = np.zeros((2, SIZE, 4), dtype=np.float32)
    out[0] = table(lut)
    out[1, :, 0] = moment[::16]
    out.setflags(write=False)
    return out


def _linear(tab: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``tab`` (M, C) read linearly at ``s`` in [0, 1], as a sampler at texel centres."""
    x = np.clip(s, 0.0, 1.0) * (len(tab) - 1)
    i0 = np.clip(np.floor(x).astype(np.int64), 0, len(tab) - 1)
    i1 = np.minimum(i0 + 1, len(tab) - 1)
    a = (x - i0)[:, None]
    return (1 - a) * tab[i0].astype(np.float64) + a * tab[i1]


def centroid(lut: np.ndarray, sf: np.ndarray, sb: np.ndarray) -> np.ndarray:
    """Where along slabs from ``sf`` to ``sb`` their extinction lies: the fraction ``u`` in
    [0, 1] of the slab at the extinction-weighted mean scalar (1/2 where the slab's ends differ
    by less than :data:`EPSILON` or it holds no extinction), as ``slab_centroid`` in
    ``common.glsl`` computes it."""
    sf, sb = np.asarray(sf, dtype=np.float64), np.asarray(sb, dtype=np.float64)
    tex = texture(lut)
    d_i = _linear(tex[0], sb)[:, 3] - _linear(tex[0], sf)[:, 3]
    d_m = _linear(tex[1], sb)[:, 0] - _linear(tex[1], sf)[:, 0]
    ds = sb - sf
    ok = (np.abs(ds) >= EPSILON) & (np.abs(d_i) > 1e-7)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d_m / np.where(ok, d_i, 1.0) - sf) / np.where(ok, ds, 1.0)
    return np.where(ok, np.clip(u, 0.0, 1.0), 0.5)


def self_shadow(alpha: np.ndarray, ratio) -> np.ndarray:
    """The factor on the light a slab of opacity ``alpha`` scatters towards the eye for its
    own material's shadow (``slab_self_shadow`` in ``common.glsl``): a slab of one extinction
    that the eye crosses over an optical depth ``tau_e`` and the light over ``ratio * tau_e``
    scatters ``(tau_e / (tau_e + tau_l)) (1 - exp(-(tau_e + tau_l)))`` of the light that
    reached its plane instead of ``alpha`` of it."""
    alpha = np.asarray(alpha, dtype=np.float64)
    ratio = np.asarray(ratio, dtype=np.float64)
    tau_e = -np.log1p(-np.clip(alpha, 0.0, ALPHA_MAX))
    tau = tau_e * (1.0 + ratio)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = -np.expm1(-tau) / ((1.0 + ratio) * alpha)
    return np.where(tau < 1e-4, 1.0 - 0.5 * tau_e * ratio, np.where(alpha > 0, g, 1.0))


def split_slab(
    lut: np.ndarray, sf: np.ndarray, sm: np.ndarray, sb: np.ndarray, exponent
) -> tuple[np.ndarray, np.ndarray]:
    """A slab classified as its two halves, from the scalars at its front, middle and back
    (``classify_slab`` in ``common.glsl``): each half by :func:`slab` for half the step, the
    front one composited over the back one. Returns the RGBA ``(M, 4)`` and where the slab's
    extinction lies (:func:`centroid` of each half, weighted by what each contributes).

    One slab spans about a voxel at the default slice count; within it the trilinear scalar
    across a sharp boundary (air to metal) is far from the straight line a single slab assumes,
    and where the boundary falls in the slab showed as stripes along the slices' lines on flat
    faces (Engine: RMS 2.4/255 against 1024 slices; halved slabs: 0.65)."""
    half = 0.5 * np.asarray(exponent, dtype=np.float64)
    p, q = slab(lut, sf, sm, half), slab(lut, sm, sb, half)
    c1, c2 = centroid(lut, sf, sm), centroid(lut, sm, sb)
    a = 1.0 - (1.0 - p[:, 3]) * (1.0 - q[:, 3])
    wq = (1.0 - p[:, 3]) * q[:, 3]
    out = np.empty_like(p)
    out[:, 3] = a
    with np.errstate(divide="ignore", invalid="ignore"):
        rgb = (p[:, :3] * p[:, 3:4] + q[:, :3] * wq[:, None]) / a[:, None]
        centre = (p[:, 3] * 0.5 * c1 + wq * (0.5 + 0.5 * c2)) / np.maximum(p[:, 3] + wq, 1e-20)
    out[:, :3] = np.where(a[:, None] > 0, rgb, p[:, :3])
    return out, np.where(a > 0, centre, 0.0)


def slab(lut: np.ndarray, sf: np.ndarray, sb: np.ndarray, exponent) -> np.ndarray:
    """RGB and opacity ``(M, 4)`` of slabs from ``sf`` to ``sb`` for a step of ``exponent``
    reference steps, as the shaders compute them (``classify_slab`` in ``common.glsl``)."""
    sf, sb = np.asarray(sf, dtype=np.float64), np.asarray(sb, dtype=np.float64)
    lut = np.asarray(lut, dtype=np.float64)
    tab = table(lut)
    front, back = _linear(tab, sf), _linear(tab, sb)
    ds = sb - sf
    d = back - front
    mid = _linear(lut, 0.5 * (sf + sb))
    near = np.abs(ds) < EPSILON
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(near, _tau(mid[:, 3]), d[:, 3] / np.where(near, 1.0, ds))
        weighted = np.abs(d[:, 3]) > 1e-7
        rgb = np.where(
            (weighted & ~near)[:, None],
            d[:, :3] / np.where(weighted, d[:, 3], 1.0)[:, None],
            mid[:, :3],
        )
    out = np.empty((len(sf), 4))
    out[:, :3] = rgb
    out[:, 3] = -np.expm1(-np.asarray(exponent) * tau)
    return out
