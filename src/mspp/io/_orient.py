"""Putting a volume's axes the right way round: index axes turned onto the nearest world axes.

The renderer draws ``data[z][y][x]`` with +x, +y, +z along its box axes. Medical formats say
where each index axis points in patient space; mspp shows such volumes in LPS (x towards the
patient's left, y posterior, z superior: the DICOM and NRRD convention), so that ``--up +z``
puts the head at the top. A file whose axes run another way (NIfTI is RAS, a DICOM series may be
sagittal, a slice stack may run feet to head or head to feet) is flipped and transposed, as NumPy
views, onto those axes. Oblique axes go to the nearest world axis, with a note.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import MsppWarning

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0])


def safe_norm(v: np.ndarray, axis: int | None = None) -> np.ndarray:
    """``np.linalg.norm`` without overflow for components beyond 1e154 (scaled by the largest
    magnitude first)."""
    v = np.asarray(v, dtype=np.float64)
    m = np.abs(v).max(axis=axis, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(
            m > 0, m * np.linalg.norm(np.where(m > 0, v / m, 0), axis=axis, keepdims=True), 0
        )
    return out.squeeze() if axis is None else np.squeeze(out, axis=axis)


def to_world_axes(
    data: np.ndarray, axes: np.ndarray
) -> tuple[np.ndarray, tuple[float, float, float], str]:
    """Flip and transpose ``data`` so that its index axes run along +x, +y, +z of the world.

    Parameters
    ----------
    data : numpy.ndarray
        ``[z][y][x]``.
    axes : numpy.ndarray
        3 x 3; column ``i`` is the world vector of one step along index axis ``i`` (x, y, z),
        its length the spacing.

    Returns
    -------
    data : numpy.ndarray
        A view, ``[z][y][x]`` in world axis order.
    spacing : tuple of float
        ``(sx, sy, sz)`` along the world axes.
    note : str
        What was done ("" when nothing was), for ``mspp info``.
    """
    axes = np.asarray(axes, dtype=np.float64)
    if axes.shape != (3, 3) or not np.all(np.isfinite(axes)):
        return data, (1.0, 1.0, 1.0), "axes unknown"
    lengths = safe_norm(axes, axis=0)
    if np.any(lengths <= 0):
        return data, (1.0, 1.0, 1.0), "degenerate axes"
    unit = axes / lengths
    # Greedy assignment, largest component first, so the result is always a permutation.
    world_of = [-1, -1, -1]
    taken: set[int] = set()
    for flat in np.argsort(-np.abs(unit), axis=None):
        w, i = divmod(int(flat), 3)
        if world_of[i] < 0 and w not in taken:
            world_of[i] = w
            taken.add(w)
    signs = [float(np.sign(unit[world_of[i], i])) or 1.0 for i in range(3)]
    angle = max(math.degrees(math.acos(min(1.0, abs(unit[world_of[i], i])))) for i in range(3))

    out = data
    notes = []
    # array axis of index axis i is 2 - i
    for i in range(3):
        if signs[i] < 0:
            out = np.flip(out, axis=2 - i)
            notes.append(f"{'xyz'[i]} flipped")
    # new array axis for world axis w: 2 - w; it comes from index axis i with world_of[i] == w
    index_of = {w: i for i, w in enumerate(world_of)}
    order = [2 - index_of[2 - a] for a in range(3)]
    if order != [0, 1, 2]:
        out = np.transpose(out, order)
        notes.append("axes " + "".join("xyz"[index_of[w]] for w in range(3)) + " -> xyz")
    spacing = tuple(float(lengths[index_of[w]]) for w in range(3))
    if angle > 1e-3:
        notes.append(f"oblique by up to {angle:.1f} deg, shown on the nearest axes")
    return out, spacing, ", ".join(notes)  # type: ignore[return-value]


def usable_axes(
    axes: np.ndarray, dims, name: str, label: str = "directions"
) -> tuple[np.ndarray | None, tuple[float, float, float], list[str]]:
    """The axes a header gives (3 x 3, column ``i`` the world step of index axis ``i``) made
    usable, the spacing along them, and notes for ``mspp info``.

    When every column is finite and non-zero the directions are kept and their lengths go
    through :func:`~._base.repair_spacing` (a box too thin to draw); else the axes are unknown
    (``None``: the data is shown as stored) and the spacing is the usable lengths, each unusable
    one repaired (``label`` names the field in the note). Repairs are announced with one
    :class:`~mspp.errors.MsppWarning`.
    """
    from ._base import repair_spacing

    axes = np.asarray(axes, dtype=np.float64)
    cols = [axes[:, i] for i in range(3)]
    lengths = [float(safe_norm(c)) if np.all(np.isfinite(c)) else math.nan for c in cols]
    spacing, note = repair_spacing(lengths, dims, name)
    notes = [note] if note else []
    if not all(math.isfinite(x) and x > 0 for x in lengths):
        notes = [f"{note}; {label} not usable, axes as stored"]
        return None, spacing, notes
    out = np.stack([c / n * x for c, n, x in zip(cols, lengths, spacing, strict=True)], 1)
    return out, spacing, notes


def signed_spacing(
    sp, dims, name: str
) -> tuple[np.ndarray | None, tuple[float, float, float], list[str]]:
    """Axes from a per-axis spacing that may be negative (its axis runs the other way), the
    usable spacing and notes for ``mspp info``.

    Unusable values are repaired by :func:`~._base.repair_spacing`; a negative one flips its
    axis (the axes are then ``diag(spacing)`` with signs, else ``None``: as stored). Each is
    announced with one :class:`~mspp.errors.MsppWarning`.
    """
    from ._base import repair_spacing

    sp = [float(x) for x in sp]
    spacing, note = repair_spacing([abs(x) for x in sp], dims, name)
    notes = [note] if note else []
    if not any(x < 0 for x in sp):
        return None, spacing, notes
    flipped = ", ".join("xyz"[i] for i in range(3) if sp[i] < 0)
    notes.append(f"negative in the file ({', '.join(f'{x:g}' for x in sp)}): {flipped} flipped")
    warnings.warn(f"{name}: spacing {notes[-1]}", MsppWarning, stacklevel=3)
    signs = [math.copysign(x, y) for x, y in zip(spacing, sp, strict=True)]
    return np.diag(signs), spacing, notes


def spaced_volume(data, sp, dims, f: int, options, name: str, meta: dict):
    """A :class:`~mspp.scene.Volume` of ``data`` (``[z][y][x]`` as stored, shrunk by ``f``
    while it was read) with the per-axis spacing ``sp`` a file gives: unusable values repaired
    and a negative one flipping its axis (:func:`signed_spacing`), the spacing grown by the
    shrink (announced), and what was done in ``meta``."""
    from ..scene import Volume
    from ._base import announce_shrunk

    flips, spacing, notes = signed_spacing(sp, dims, name)
    if f > 1:  # the same box, larger voxels
        grow, meta["downsampled"] = announce_shrunk(name, dims, data, f, options)
        spacing = tuple(float(x) for x in np.asarray(spacing) * grow)
    if flips is not None:
        data, spacing, meta["orientation"] = to_world_axes(data, np.sign(flips) * spacing)
    if notes:
        meta["spacing"] = "; ".join(notes)
    return Volume(data, spacing=spacing, name=name, meta=meta)
