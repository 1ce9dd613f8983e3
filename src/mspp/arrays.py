"""Volumes from arrays: what :func:`mspp.render`, :class:`mspp.Renderer` and :class:`mspp.Viewer`
take besides a :class:`~mspp.scene.Volume`.

- a NumPy array ``[z][y][x]`` (any real dtype; a boolean mask becomes 0 / 1, a label array
  keeps its label values), unit spacing unless ``spacing=`` says otherwise;
- anything ``numpy.asarray`` turns into one, such as a dask array (computed here: pass a
  Volume to convert once);
- an xarray ``DataArray``: dims named ``x``, ``y``, ``z`` are put in the order ``z, y, x``
  (other names are taken in their order as ``[z][y][x]``), and each dim's coordinate, where it
  has one, gives the spacing along it (evenly spaced within 0.1 %; a decreasing coordinate
  flips that axis so that index and coordinate grow together).

Neither dask nor xarray is imported here: a DataArray is known by its type's module.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from .errors import InputError
from .scene import Volume

__all__ = ["as_volume"]


def _is_dataarray(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "xarray" and type(obj).__name__ == "DataArray"


def _coordinate_step(da, dim: str) -> float | None:
    """The even step of ``dim``'s coordinate (negative: decreasing), or None without one."""
    if dim not in da.coords:
        return None
    c = np.asarray(da.coords[dim].values)
    if c.ndim != 1 or c.size < 2:
        return None
    if c.dtype.kind not in "uif":
        raise InputError(
            f"coordinate {dim!r} is not numeric ({c.dtype}); give spacing=(sx, sy, sz)"
        )
    d = np.diff(c.astype(np.float64))
    step = float(d.mean())
    if step == 0 or not np.all(np.isfinite(d)) or np.abs(d - step).max() > 1e-3 * abs(step):
        raise InputError(
            f"coordinate {dim!r} is not evenly spaced (steps {d.min():g}..{d.max():g});"
            " give spacing=(sx, sy, sz)"
        )
    return step


def _from_dataarray(da, spacing) -> tuple[np.ndarray, tuple | None, str]:
    dims = tuple(str(d) for d in da.dims)
    if len(dims) != 3:
        raise InputError(f"volume data must be 3-D [z][y][x], got dims {dims}")
    if {d.lower() for d in dims} == {"x", "y", "z"}:
        order = sorted(dims, key=lambda d: "zyx".index(d.lower()))
        da = da.transpose(*order)
        dims = tuple(order)
    data = np.asarray(da.values)
    if spacing is None:
        steps = [_coordinate_step(da, d) for d in dims]  # z, y, x
        for axis, step in enumerate(steps):
            if step is not None and step < 0:
                data = np.flip(data, axis=axis)
        spacing = tuple(1.0 if s is None else abs(s) for s in reversed(steps))
    name = da.name if isinstance(da.name, str) and da.name else "volume"
    return data, spacing, name


def as_volume(data, spacing: Sequence[float] | None = None, *, name: str | None = None) -> Volume:
    """``data`` as a :class:`Volume` (see the module's description of what is taken).

    Parameters
    ----------
    data : Volume, numpy.ndarray, dask array, xarray.DataArray or array-like
        The voxels, ``[z][y][x]``.
    spacing : (sx, sy, sz), optional
        Voxel size; replaces a Volume's or the coordinates' spacing. Default: a Volume's own,
        a DataArray's coordinates, else 1.
    name : str, optional
        The label for messages.
    """
    if isinstance(data, Volume):
        if spacing is None and name is None:
            return data
        out = Volume(
            data.data,
            spacing=data.spacing if spacing is None else spacing,
            window=data.window,
            name=data.name if name is None else name,
            meta=data.meta,
        )
        out._range, out._auto = data._range, data._auto
        return out
    if isinstance(data, str | bytes | os.PathLike):
        raise InputError(
            f"volume data must be a Volume or an array, got a {type(data).__name__}"
            " (read a file with mspp.load)"
        )
    label = "volume"
    if _is_dataarray(data):
        array, spacing, label = _from_dataarray(data, spacing)
    else:
        try:
            array = np.asarray(data)
        except Exception as exc:  # what an array-like raises converting is its own
            raise InputError(f"cannot use a {type(data).__name__} as volume data: {exc}") from None
    if array.dtype == object:
        raise InputError(f"cannot use a {type(data).__name__} as volume data")
    return Volume(
        array, spacing=(1.0, 1.0, 1.0) if spacing is None else spacing, name=name or label
    )
