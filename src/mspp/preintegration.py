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
  ``(W(sb) - W(sf)) / (I(sb) - I(sf))``. Self-attenuation inside one slab is left out, as in
  Engel et al.'s fast variant.
- Where ``|sb - sf| < EPSILON`` the difference quotient loses its digits; the slab is then
  point-sampled at the mean scalar (the exact limit, to within ``tau'' * EPSILON^2``).

The table depends on the transfer function only, not on the step: one table serves the eye and
the light samples, and it is rebuilt (and uploaded) only when the transfer function changes.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["ALPHA_MAX", "EPSILON", "SIZE", "slab", "table"]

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


def _linear(tab: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``tab`` (M, C) read linearly at ``s`` in [0, 1], as a sampler at texel centres."""
    x = np.clip(s, 0.0, 1.0) * (len(tab) - 1)
    i0 = np.clip(np.floor(x).astype(np.int64), 0, len(tab) - 1)
    i1 = np.minimum(i0 + 1, len(tab) - 1)
    a = (x - i0)[:, None]
    return (1 - a) * tab[i0].astype(np.float64) + a * tab[i1]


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
