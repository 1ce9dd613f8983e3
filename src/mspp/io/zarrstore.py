"""Zarr reader: plain zarr arrays (v2 and v3) and OME-Zarr multiscale images, from a folder or,
through fsspec, a URL (``file://``, ``http(s)://``, ``s3://`` with s3fs).

The store is read chunk-wise, slab by slab along z, into a NumPy array within the memory budget
(downsampled while it is read by :class:`~mspp.resample.Shrinker`, like the streaming readers),
so a store larger than the budget is never held whole. A chunk the store lacks would read as the
array's fill value without a word from zarr; the reader counts the stored chunks and refuses a
store with missing ones unless told that the writer left empty chunks out.

OME-Zarr (0.1 to 0.5): the multiscales' level (0, the full resolution, by default) is read; its
``scale`` transform (times the multiscales' own) gives the spacing of the z, y, x axes and the
axes' units go into ``meta["units"]``; other axes (t, c) must have size 1.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError, MsppWarning
from ..lazy import LazyArray
from ..progress import Bar
from ..scene import Volume
from ._base import (
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    reading,
    shrink_factor,
)

MARKERS = (".zarray", ".zgroup", "zarr.json")
"""Files at the root of a zarr store (v2 array, v2 group, v3 node)."""

INSTALL = "pip install 'mspp[zarr]'"

SLAB_BYTES = 64 * 2**20
"""Bytes of input read at a time at most (whole chunks along z, at least one chunk's height;
within a budget, a quarter of it)."""


def is_url(path) -> bool:
    """True for ``scheme://...`` (not a Windows drive letter)."""
    s = str(path)
    return "://" in s and len(s.split("://", 1)[0]) > 1


def is_store(path: Path) -> bool:
    """A folder that is a zarr store (array or group)."""
    return path.is_dir() and any((path / m).is_file() for m in MARKERS)


def _open(source: str):
    try:
        import zarr
    except ImportError:
        raise InputError(f"reading zarr stores needs the zarr package: {INSTALL}") from None
    if is_url(source) and not source.startswith("file://"):
        try:
            import fsspec  # noqa: F401
        except ImportError:
            raise InputError(f"reading {source} needs fsspec: {INSTALL}") from None
    if source.startswith("file://"):
        source = source[len("file://") :]
        if not Path(source).exists():
            raise InputError(f"input not found: {source}")
    try:
        return zarr.open(source, mode="r")
    except ImportError as exc:  # fsspec's http needs aiohttp, s3 needs s3fs
        raise InputError(f"reading {source} needs {exc.name or exc}: {INSTALL}") from None
    except FileNotFoundError:
        raise InputError(f"no zarr array or group at {source}") from None


def _multiscales(attrs: dict):
    ome = attrs.get("ome")
    if isinstance(ome, dict) and "multiscales" in ome:
        return ome["multiscales"]
    return attrs.get("multiscales")


def _axes(ms: dict, ndim: int, what: str) -> list[dict]:
    axes = ms.get("axes")
    if axes is None:  # OME-Zarr 0.1/0.2: always t, c, z, y, x
        axes = ["t", "c", "z", "y", "x"][-ndim:]
    if not isinstance(axes, list) or len(axes) != ndim:
        n = len(axes) if isinstance(axes, list) else axes
        raise InputError(f"{what}: the multiscales' axes ({n}) do not match the array's {ndim}-D")
    out = []
    for a in axes:
        a = {"name": a} if isinstance(a, str) else a
        if not isinstance(a, dict) or not isinstance(a.get("name"), str):
            raise InputError(f"{what}: malformed multiscales axis {a!r}")
        out.append(a)
    return out


def _scale(transforms, ndim: int, what: str) -> np.ndarray:
    scale = np.ones(ndim)
    if transforms is None:
        return scale
    if not isinstance(transforms, list):
        raise InputError(f"{what}: coordinateTransformations must be a list")
    for t in transforms:
        if not isinstance(t, dict) or t.get("type") != "scale":
            continue
        s = t.get("scale")
        if not isinstance(s, list) or len(s) != ndim:
            got = len(s) if isinstance(s, list) else s
            raise InputError(
                f"{what}: a scale transform has {got} values for the {ndim} axes"
                + (" (scales in a file are not read)" if "path" in t else "")
            )
        try:
            scale = scale * np.asarray(s, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{what}: the scale {s} is not numbers") from None
    return scale


def _ome(group, source: str, level: int | None, meta: dict):
    """The array of the chosen level, its axes and scale (per array axis)."""
    what = f"OME-Zarr {source}"
    mss = _multiscales(group.attrs.asdict())
    if not isinstance(mss, list) or not mss or not isinstance(mss[0], dict):
        raise InputError(
            f"{what}: the zarr group has no OME multiscales metadata; give the path of one of"
            f" its arrays ({', '.join(sorted(group.array_keys())) or 'none'})"
        )
    ms = mss[0]
    datasets = ms.get("datasets")
    if not isinstance(datasets, list) or not datasets:
        raise InputError(f"{what}: the multiscales list no datasets")
    level = 0 if level is None else level
    if not 0 <= level < len(datasets):
        raise InputError(f"{what}: level {level} not in the multiscales' 0..{len(datasets) - 1}")
    ds = datasets[level]
    path = ds.get("path") if isinstance(ds, dict) else None
    if not isinstance(path, str):
        raise InputError(f"{what}: level {level} has no path")
    try:
        arr = group[path]
    except KeyError:
        raise InputError(f"{what}: level {level}'s array {path!r} is not in the store") from None
    if not hasattr(arr, "shape"):
        raise InputError(f"{what}: level {level}'s {path!r} is a group, not an array")
    axes = _axes(ms, arr.ndim, what)
    for i, other in enumerate(datasets):  # every level's metadata agrees with the axes
        if isinstance(other, dict):
            _scale(other.get("coordinateTransformations"), arr.ndim, f"{what}: level {i}")
    scale = _scale(ds.get("coordinateTransformations"), arr.ndim, f"{what}: level {level}")
    scale = scale * _scale(ms.get("coordinateTransformations"), arr.ndim, f"{what}: multiscales")
    meta["format"] = "ome-zarr"
    meta["level"] = f"{level} of {len(datasets)} ({path})"
    return arr, axes, scale


def _is_time(axis: dict) -> bool:
    return axis.get("type") == "time" or str(axis.get("name", "")).lower() == "t"


def _spatial(axes: list[dict], shape, what: str, step: int | None = None) -> tuple[list[int], dict]:
    """Array axes of z, y, x and the index fixed for every other axis: ``step`` on a time
    axis (``mspp.load_series``), 0 on one of size 1."""
    names = [a["name"].lower() for a in axes]
    if {"x", "y", "z"} <= set(names):
        order = [names.index(n) for n in "zyx"]
    else:
        order = [i for i, a in enumerate(axes) if a.get("type") == "space"]
        if len(order) != 3:
            raise InputError(f"{what}: axes {names}: a volume needs z, y and x")
    fixed = {}
    for i, n in enumerate(shape):
        if i not in order:
            if step is not None and _is_time(axes[i]):
                if not 0 <= step < n:
                    raise InputError(f"{what}: no time step {step}; the t axis has {n}")
                fixed[i] = step
                continue
            if n != 1:
                raise InputError(
                    f"{what}: axis {names[i]!r} has {n} entries; only one is read"
                    + (" (a time series: mspp.load_series, --series)" if _is_time(axes[i]) else "")
                )
            fixed[i] = 0
    return order, fixed


MAX_CHUNKS = 1 << 21
"""More chunks than this are refused: counting (or reading) them would take minutes."""


def _check_chunks(arr, what: str, remote: bool) -> None:
    if arr.nchunks > MAX_CHUNKS:
        raise InputError(
            f"{what}: {arr.nchunks} chunks of {arr.chunks} voxels (at most {MAX_CHUNKS} are"
            " read); rechunk the array into larger chunks"
        )
    try:
        have, need = arr.nchunks_initialized, arr.nchunks
    except (NotImplementedError, TypeError, AttributeError, OSError):
        have, need = 0, arr.nchunks  # a store that cannot list its keys
    if have == 0 and remote:  # most HTTP servers list no folders: nothing to count
        warnings.warn(
            f"{what}: the server lists no chunks, so missing chunks cannot be told from empty"
            " ones (they read as the fill value)",
            MsppWarning,
            stacklevel=3,
        )
    elif have < need:
        raise InputError(
            f"{what}: {need - have} of {need} chunks are missing (zarr would read them as the"
            f" fill value {arr.fill_value}); give --missing-chunks fill if the writer left"
            " empty chunks out"
        )


def _read(
    slab: Callable[[int, int], np.ndarray], dims, dtype, step: int, options, label: str
) -> tuple[np.ndarray, int]:
    """The volume ``dims`` (x, y, z) read slab by slab (``slab(z0, z1)`` -> ``[z][y][x]``),
    downsampled to the budget while it is read."""
    from ..resample import Shrinker

    nz = dims[2]
    f = shrink_factor(dims, dtype, options)
    sink = Shrinker(dims, dtype, (f, f, f)) if f > 1 else None
    out = np.empty(dims[::-1], dtype=dtype) if sink is None else None
    # the shrinker converts what it is fed to float64: fed in pieces, a 32nd of the budget
    budget = options.max_bytes or SLAB_BYTES
    piece = max(dims[0], min(Shrinker.ROWS, budget // 32))
    bar = Bar(label, nz)
    try:
        for z0 in range(0, nz, step):
            z1 = min(nz, z0 + step)
            part = slab(z0, z1)
            if sink is None:
                out[z0:z1] = part
            else:
                flat = np.ascontiguousarray(part).reshape(-1)
                for i in range(0, flat.size, piece):
                    sink.feed(flat[i : i + piece])
            bar(z1)
    finally:
        bar.close()
    return (out if sink is None else sink.out), f


def time_steps(path, options: ReadOptions | None = None) -> tuple[int, float | None, str | None]:
    """``(count, step, unit)`` of an OME-Zarr image's t axis (1, None, None without one): the
    steps and the time between them from the level's ``scale``."""
    options = options or ReadOptions()
    source = str(path)
    with reading(f"zarr store {source}"):
        node = _open(source)
        if hasattr(node, "shape"):
            return 1, None, None
        arr, axes, scale = _ome(node, source, options.level, {})
    for i, axis in enumerate(axes):
        if _is_time(axis) and arr.shape[i] > 1:
            return int(arr.shape[i]), float(scale[i]), axis.get("unit")
    return 1, None, None


def read(path, options: ReadOptions | None = None, step: int | None = None) -> Volume:
    """Read a zarr array or an OME-Zarr image (a folder or a URL) as ``[z][y][x]``; ``step``:
    that index of its t axis (only that step's chunks are read)."""
    options = options or ReadOptions()
    source = str(path)
    label = source.rstrip("/").rsplit("/", 1)[-1] or source
    meta: dict = {"format": "zarr"}
    with reading(f"zarr store {source}"):
        node = _open(source)
        if hasattr(node, "shape"):
            arr = node
            if arr.ndim < 3 or any(n != 1 for n in arr.shape[:-3]):
                raise InputError(
                    f"{source} holds an array of shape {arr.shape}; a volume needs 3-D"
                )
            if options.level is not None:
                raise InputError(f"{source} is a plain zarr array; --level is for OME-Zarr")
            extra = [{"name": f"axis {i}"} for i in range(arr.ndim - 3)]
            axes = [*extra, *({"name": n} for n in "zyx")]
            scale = np.ones(arr.ndim)
        else:
            arr, axes, scale = _ome(node, source, options.level, meta)
        what = f"zarr store {source}"
        order, fixed = _spatial(axes, arr.shape, what, step)
        dtype = np.dtype(arr.dtype)
        if dtype.kind == "b":
            dtype = np.dtype(np.uint8)
        if dtype.kind not in "uif":
            raise InputError(f"{what} holds {arr.dtype}, not scalar numbers")
        meta["zarr"] = f"v{arr.metadata.zarr_format}, chunks {arr.chunks}"
        if options.missing_chunks != "fill":
            _check_chunks(arr, what, is_url(source) and not source.startswith("file://"))
        shape = [arr.shape[i] for i in order]  # z, y, x
        dims = check_dims(shape[::-1], f"cannot read {what}")

        def slab(z0: int, z1: int) -> np.ndarray:
            sel = [fixed.get(i, slice(None)) for i in range(arr.ndim)]
            sel[order[0]] = slice(z0, z1)
            part = np.asarray(arr[tuple(sel)])
            kept = sorted(order)
            part = part.transpose([kept.index(i) for i in order])
            return part.astype(dtype, copy=False)

        zchunk = arr.chunks[order[0]]
        plane = max(1, dims[0] * dims[1] * dtype.itemsize)
        slab_bytes = (
            SLAB_BYTES if options.max_bytes is None else min(SLAB_BYTES, options.max_bytes // 4)
        )
        step = max(zchunk, slab_bytes // plane // zchunk * zchunk)
        if options.lazy:  # nothing read now: bricks from their chunks when drawn
            data, f = LazyArray(arr, axes=order, fixed=fixed, label=label), 1
            meta["read"] = "lazily: each brick from the chunks under it, when drawn"
        else:
            data, f = _read(slab, dims, dtype, step, options, f"reading {label}")
    units = {axes[i].get("unit") for i in order} - {None}
    if units:
        meta["units"] = (
            units.pop()
            if len(units) == 1
            else ", ".join(str(axes[i].get("unit", "?")) for i in order)
        )
    spacing = np.array([scale[order[2]], scale[order[1]], scale[order[0]]], dtype=np.float64)
    if f > 1:
        grow, meta["downsampled"] = announce_shrunk(label, dims, data, f, options)
        spacing = spacing * grow
    return Volume(data, spacing=tuple(float(s) for s in spacing), name=label, meta=meta)


FORMAT = Format(
    name="zarr",
    description="zarr v2/v3 arrays and OME-Zarr images: a folder or a URL (fsspec)",
    extensions=(".zarr",),
    sniff=lambda head: False,
    read=read,
    folder=True,
)
