"""Time series: a lazy sequence of volumes of one shape and type, read one step at a time.

:func:`load_series` takes a 4-D NIfTI file (all its volumes, the time step from the header), an
OME-Zarr image with a t axis (one step's chunks read at a time), a DICOM folder of several
temporal phases (:func:`mspp.io.dicom.phases`: one step a phase), a folder, a glob or a list of
volume files (sorted by the numbers in their names), or a 4-D NumPy / dask / xarray array whose
first dimension (an xarray's ``t`` or ``time``) is time. The :class:`Series` it returns has a
length, indexing and iteration; a step is read when it is asked for and only the last one read
is kept, so a long series takes the memory of one step. Every step must have the first one's
dims and dtype, and numbered files must not skip a number: otherwise :class:`InputError`.
Iterating reads each next step in a background thread while the caller draws the one before
(:meth:`Series.prefetch`).
"""

from __future__ import annotations

import glob as globbing
import math
import re
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from .arrays import _coordinate_step, _is_dataarray, as_volume
from .errors import InputError
from .scene import Volume

__all__ = ["Series", "SeriesPlayer", "StepRef", "load_series", "series_files"]

SERIES_SUFFIXES = (".nrrd", ".nhdr", ".nii", ".nii.gz", ".npy", ".npz", ".vti", ".vtk", ".slc")
"""Files a folder or glob of a time series is made of (a DICOM or TIFF folder is one volume)."""

_NUMBER = re.compile(r"(\d+)")


class Series(Sequence):
    """A time series of volumes, read lazily: ``len(s)``, ``s[k]``, ``for v in s``.

    Parameters
    ----------
    count : int
        Steps.
    read : callable
        ``read(k)`` returns step ``k`` as a :class:`~mspp.scene.Volume`.
    name : str
        For messages and ``mspp info``.
    time_step : float, optional
        Time between steps (None: not known).
    time_unit : str, optional
        Its unit (``s``, ``ms``, ...).
    labels : sequence of str, optional
        What each step is (its file), for messages.
    """

    def __init__(
        self,
        count: int,
        read: Callable[[int], Volume],
        *,
        name: str = "series",
        time_step: float | None = None,
        time_unit: str | None = None,
        labels: Sequence[str] | None = None,
        refs: Callable[[int], tuple[str, int]] | None = None,
    ) -> None:
        if count < 1:
            raise InputError(f"{name}: a time series needs at least one step")
        self._count = count
        self._read = read
        self.name = name
        self.time_step = time_step
        self.time_unit = time_unit
        self.labels = list(labels) if labels is not None else None
        self._refs = refs  # k -> (source, index in it): where step k is read from
        self._read_args: tuple = (None, {})  # (ReadOptions, load's keywords) of a file series
        self.window: tuple[float, float] | None = None  # given to every step when set
        self._first: Volume | None = None
        self._zero: Volume | None = None  # step 0 with the window
        self._last: tuple[int, Volume] | None = None
        self._ahead: tuple[int, Future] | None = None  # the step read in the background
        self._pool: ThreadPoolExecutor | None = None

    def __len__(self) -> int:
        return self._count

    def _label(self, k: int) -> str:
        return self.labels[k] if self.labels else f"step {k} of {self.name}"

    @property
    def first(self) -> Volume:
        """Step 0 (kept: its dims and dtype are what every step must have)."""
        if self._first is None:
            self._first = self._read(0)
        return self._first

    @property
    def dims(self) -> tuple[int, int, int]:
        return self.first.dims

    @property
    def dtype(self) -> np.dtype:
        return self.first.data.dtype

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(self._count))]
        try:
            k = int(k)
        except (TypeError, ValueError):
            raise TypeError(f"series indices must be integers, got {type(k).__name__}") from None
        if k < 0:
            k += self._count
        if not 0 <= k < self._count:
            raise IndexError(f"step {k} out of range: the series has {self._count}")
        if k == 0:  # kept: the last step read and the one read ahead stay (a player's
            return self._step_zero()  # window or panel asks for step 0 between steps)
        if self._last is not None and self._last[0] == k:
            return self._last[1]
        ahead, self._ahead = self._ahead, None
        if ahead is not None and ahead[0] == k:
            v = ahead[1].result()  # read while the step before was drawn
        else:
            v = self._read(k)
        self._check(k, v)
        if self.window is not None and v.window != self.window:
            v = v.with_window(self.window)
        self._last = (k, v)
        return v

    def _step_zero(self) -> Volume:
        """Step 0 with the series' window (made once per window)."""
        v = self.first
        if self.window is not None and v.window != self.window:
            if self._zero is None or self._zero.window != self.window:
                self._zero = v.with_window(self.window)
            v = self._zero
        return v

    def check_steps(self) -> None:
        """Read every step once (one at a time: memory of one step), raising
        :class:`InputError` at the first whose dims or dtype differ from step 0's."""
        for k in range(1, self._count):
            self._check(k, self._read(k))

    def prefetch(self, k: int, stage: Callable[[Volume], object] | None = None) -> None:
        """Start reading step ``k`` (wrapping round) in a background thread, so that reading
        it overlaps drawing the one before; ``self[k]`` then takes it (an error reading it is
        raised there). At most one step is read ahead: memory holds two steps at most.
        ``stage(volume)``, when given, is then called on that thread too (a renderer's
        :meth:`~mspp.gpu.staging.TextureStager.stage`: the step written into a spare
        texture while the one before is drawn)."""
        k %= self._count
        if self._ahead is not None and self._ahead[0] == k:
            return
        if k == 0 and (stage is None or self._count == 1):
            return  # step 0 is kept (and staged only as playback wraps round to it)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="mspp-series")
        self._ahead = (k, self._pool.submit(self._read_ahead, k, stage))

    def _read_ahead(self, k: int, stage=None) -> Volume:
        """Step ``k`` as the background reader gives it: read (step 0: the one kept), and for
        integer data in memory its empty-space blocks and value range computed too, so that
        drawing it costs little more than its upload (the renderer takes them,
        :attr:`Volume._blocks`; step 0 keeps them); then ``stage(step)`` when given."""
        v = self._step_zero() if k == 0 else self._read(k)
        if isinstance(v.data, np.ndarray) and v.data.dtype.kind in "ui" and v._blocks is None:
            from .emptyspace import block_min_max

            v._blocks = block_min_max(v.data)
            v._range = (float(v._blocks[0].min()), float(v._blocks[1].max()))
        if stage is not None:
            stage(v if self.window is None or k == 0 else v.with_window(self.window))
        return v

    def settle(self, k: int) -> None:
        """Wait for step ``k`` when it is the one being read ahead (a player drawing step 0
        next, which indexing gives at once, kept: its staging done first)."""
        ahead = self._ahead
        if ahead is not None and ahead[0] == k % self._count:
            ahead[1].result()

    def close(self) -> None:
        """Stop the background reader (a step being read is finished first)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._ahead = None

    def _check(self, k: int, v: Volume) -> None:
        f = self.first
        if v.dims != f.dims or v.data.dtype != f.data.dtype:
            raise InputError(
                f"time series steps must have the same dims and type: {self._label(0)} is"
                f" {'x'.join(map(str, f.dims))} {f.data.dtype}, {self._label(k)} is"
                f" {'x'.join(map(str, v.dims))} {v.data.dtype}"
            )

    def __iter__(self) -> Iterator[Volume]:
        """The steps in order, each next one read in the background while the caller uses
        the one before (:meth:`prefetch`)."""
        return self.playing(None)

    def playing(self, renderer=None) -> Iterator[Volume]:
        """The steps in order as :meth:`__iter__` gives them, for drawing with ``renderer``
        (a :class:`~mspp.renderer.Renderer`): the background reader also writes each next
        step into a spare texture of it (:meth:`~mspp.renderer.Renderer.stager`), which the
        renderer then draws with instead of uploading the step itself. Without a renderer,
        or one whose context cannot share (a window's), the same as iterating."""
        player = self.player(renderer)
        try:
            for k in range(self._count):
                yield player.step(k, ahead=k + 1 < self._count)
        finally:
            player.stop()

    def player(self, renderer=None) -> SeriesPlayer:
        """A :class:`SeriesPlayer` of this series for ``renderer`` (what :meth:`playing`
        drives; a player that steps itself, the notebook widget, drives one too)."""
        return SeriesPlayer(self, renderer)

    def step_ref(self, k: int) -> StepRef:
        """Step ``k`` as a small picklable :class:`StepRef`, read where it is loaded (a Dask
        worker reads its own step); only a series of files has them."""
        if self._refs is None:
            raise InputError(f"{self.name}: only a series read from files can be sent by step")
        source, index = self._refs(k)
        options, read = self._read_args
        return StepRef(source, index, options, tuple(sorted(read.items())), self.window)

    def with_window(self, window) -> Series:
        """This series with ``window`` (two numbers, or a name Volume.with_window takes,
        resolved on step 0) given to every step (a player keeps one window)."""
        w = self.first.with_window(window).window if window is not None else None
        out = Series(
            self._count,
            self._read,
            name=self.name,
            time_step=self.time_step,
            time_unit=self.time_unit,
            labels=self.labels,
            refs=self._refs,
        )
        out._first, out.window, out._read_args = self._first, w, self._read_args
        return out

    def describe(self) -> str:
        """``N steps, every T unit`` (or ``time step not given``)."""
        text = f"{self._count} step{'s' * (self._count != 1)}"
        if self.time_step is not None:
            unit = f" {self.time_unit}" if self.time_unit else ""
            return f"{text}, every {self.time_step:g}{unit}"
        return f"{text}, time step not given"


class SeriesPlayer:
    """Plays a :class:`Series` with a renderer: :meth:`step` gives step ``k`` and has the
    background reader read step ``k + 1`` and write it into the renderer's spare texture
    (:meth:`mspp.renderer.Renderer.stager`), which the renderer draws with when the step it
    draws next is that one (else it uploads the step itself: a jump, a reversed step, a
    bricked or lazy volume, :meth:`~mspp.gpu.staging.TextureStager.decline`); :meth:`stop`
    ends playback (the reader stopped, the spare released). Made, stepped and stopped on
    the renderer's thread."""

    def __init__(self, series: Series, renderer=None) -> None:
        self.series = series
        self.renderer = renderer
        self.stager = renderer.stager() if renderer is not None else None
        if self.stager is not None:
            self.stager.start()

    def step(self, k: int, ahead: bool = True) -> Volume:
        """Step ``k``, and (``ahead``) step ``k + 1`` read and staged meanwhile (wrapping
        round: step 0 is kept, not read again, and staged as any other step)."""
        if k % len(self.series) == 0:
            self.series.settle(0)  # staged as playback wrapped round
        v = self.series[k]  # taken before the next is asked for: it may be the one read ahead
        if ahead:
            stager = self.stager
            stage = None if stager is None else partial(stager.stage, after=stager.takes)
            self.series.prefetch(k + 1, stage)  # written once step k's frame has looked
        return v

    def stop(self) -> None:
        """Playback ends: a step waiting for a spare gives up, the reader stops, and the spare
        is released (memory stays one texture after playback)."""
        if self.stager is not None:
            self.stager.stop()
        self.series.close()
        if self.stager is not None:
            self.renderer._make_current()  # its textures are deleted in its own context
            self.stager.release()


@dataclass(frozen=True)
class StepRef:
    """One step of a file series by where it is (small and picklable): ``load()`` reads it
    with the series' read options and gives it the series' window."""

    source: str
    index: int
    options: object
    read: tuple
    window: tuple[float, float] | None

    def load(self) -> Volume:
        v = load_series(self.source, self.options, **dict(self.read))[self.index]
        return v if self.window is None else v.with_window(self.window)


def _numbers(name: str) -> list[int]:
    return [int(x) for x in _NUMBER.findall(name)]


def series_files(paths: Sequence[str | Path]) -> list[str]:
    """``paths`` sorted by the numbers in their names (then by name), refusing a numbering
    that skips a step: names that differ only in one number must count up by one stride."""
    files = sorted((str(p) for p in paths), key=lambda p: (_numbers(Path(p).name), p))
    names = [Path(p).name for p in files]
    parts = [_NUMBER.split(n) for n in names]
    if len(files) > 2 and len({len(p) for p in parts}) == 1:
        varying = [i for i in range(len(parts[0])) if len({p[i] for p in parts}) > 1]
        if len(varying) == 1 and varying[0] % 2 == 1:  # one number field differs
            idx = [int(p[varying[0]]) for p in parts]
            gaps = np.diff(idx)
            stride = int(gaps.min()) if gaps.size else 1
            if stride > 0 and gaps.max() != stride:
                k = int(np.argmax(gaps != stride))
                raise InputError(
                    f"time series: a step is missing between {names[k]} and {names[k + 1]}"
                    f" (the numbers go up by {stride})"
                )
    return files


def _expand(source: str) -> list[str] | None:
    """The files of a folder or glob of volumes, None when ``source`` is neither (a file, a
    DICOM / TIFF folder or a zarr store: one source)."""
    if any(c in source for c in "*?["):
        found = [p for p in globbing.glob(source) if Path(p).is_file()]
        if not found:
            raise InputError(f"no files match {source}")
        return found
    path = Path(source)
    if path.is_dir():
        from .io import zarrstore

        if zarrstore.is_store(path):
            return None
        files = [
            str(p)
            for p in path.iterdir()
            if p.is_file() and p.name.lower().endswith(SERIES_SUFFIXES)
        ]
        return files or None
    return None


def _from_array(data, spacing, time_step) -> Series:
    if _is_dataarray(data):
        dims = [str(d) for d in data.dims]
        tdim = next((d for d in dims if d.lower() in ("t", "time")), dims[0])
        if data.ndim != 4:
            raise InputError(f"a time series array must be 4-D (t, z, y, x), got dims {dims}")
        data = data.transpose(tdim, *[d for d in dims if d != tdim])
        if time_step is None:
            step = _coordinate_step(data, tdim) if tdim in data.coords else None
            time_step = abs(step) if step is not None else None
        count = data.shape[0]

        def read(k: int) -> Volume:
            return as_volume(data.isel({tdim: k}), spacing, name=f"step {k}")

        return Series(count, read, name=str(data.name or "array"), time_step=time_step)
    shape = getattr(data, "shape", None)
    if shape is None:
        data = np.asarray(data)
        shape = data.shape
    if len(shape) != 4:
        raise InputError(f"a time series array must be 4-D [t][z][y][x], got shape {shape}")

    def read_step(k: int) -> Volume:
        return as_volume(np.asarray(data[k]), spacing, name=f"step {k}")

    return Series(int(shape[0]), read_step, name="array", time_step=time_step)


def load_series(
    source,
    options=None,
    *,
    spacing: Sequence[float] | None = None,
    time_step: float | None = None,
    time_unit: str | None = None,
    **read,
) -> Series:
    """A time series from files or an array, read lazily (see the module's description).

    Parameters
    ----------
    source : str, Path, sequence of them, array or sequence of Volumes / arrays
        A 4-D NIfTI file, an OME-Zarr image with a t axis, a folder or glob of volume files, a
        list of files, a 4-D array ``[t][z][y][x]`` (NumPy, dask: one step computed at a
        time; xarray: the ``t`` / ``time`` dim, its coordinate giving the time step), or a
        list of volumes. A single 3-D volume is a series of one step.
    options : ReadOptions, optional
        As :func:`mspp.load`, for every file.
    spacing : (sx, sy, sz), optional
        Arrays: the voxel size (files: ``options.spacing``).
    time_step, time_unit : optional
        The time between steps, replacing what the file says.
    **read
        :func:`mspp.load`'s keywords (``format``, ``max_size``, ``max_bytes``, ``level``,
        ``missing_chunks``), for every file.

    Raises
    ------
    InputError
        No such file, no step, steps of different dims or dtype (raised when the step is
        read), a numbering with a step missing.
    """
    from . import io

    if isinstance(source, Series):
        return source
    if isinstance(source, str | Path) and not io.zarrstore.is_url(source):
        files = _expand(str(source))
        if files is not None:
            return _file_series(series_files(files), options, read, time_step, time_unit)
        return _single(str(source), options, read, time_step, time_unit)
    if isinstance(source, str):  # a URL: a zarr store
        return _single(source, options, read, time_step, time_unit)
    if isinstance(source, list | tuple):
        if source and all(isinstance(s, str | Path) for s in source):
            if len(source) == 1:
                return load_series(source[0], options, time_step=time_step, **read)
            # files given one by one keep their order (a folder's or a glob's are sorted)
            return _file_series(list(map(str, source)), options, read, time_step, time_unit)
        items = list(source)
        if not items:
            raise InputError("a time series needs at least one step")
        return Series(
            len(items),
            lambda k: as_volume(items[k], spacing, name=f"step {k}"),
            name="volumes",
            time_step=time_step,
            time_unit=time_unit,
        )
    if isinstance(source, Volume):
        return Series(1, lambda k: source, name=source.name, time_step=time_step)
    if not _is_dataarray(source) and len(getattr(source, "shape", ())) == 3:
        return Series(1, lambda k: as_volume(source, spacing), name="array", time_step=time_step)
    out = _from_array(source, spacing, time_step)
    out.time_unit = time_unit
    return out


def _file_series(files, options, read, time_step, time_unit) -> Series:
    from .io import load

    for f in files:
        if not Path(f).exists():
            raise InputError(f"time series step {f} does not exist")
    out = Series(
        len(files),
        lambda k: load(files[k], options, **read),
        name=f"{Path(files[0]).parent.name or '.'}/ ({len(files)} files)",
        time_step=time_step,
        time_unit=time_unit,
        labels=files,
        refs=lambda k: (files[k], 0),
    )
    out._read_args = (options, read)
    return out


def _single(source: str, options, read, time_step, time_unit) -> Series:
    """One file or store: a 4-D NIfTI or an OME-Zarr with a t axis is a series of its
    volumes, anything else a series of one step."""
    from .io import detect, dicom, finish_step, load, nifti, zarrstore

    opts = _options(options, read)
    url = zarrstore.is_url(source)
    fmt = "zarr" if url else (read.get("format") or detect(Path(source), opts).name)
    name = source.rstrip("/").rsplit("/", 1)[-1]
    if fmt == "nifti":
        header = nifti.open_header(Path(source))
        count, step, unit = nifti.time_steps(Path(source), header)

        def read_step(k: int) -> Volume:
            v = nifti.read_step(Path(source), k, opts, header)
            return finish_step(v, "nifti", opts)

    elif fmt == "zarr":
        count, step, unit = zarrstore.time_steps(source, opts)

        def read_step(k: int) -> Volume:
            if count == 1:  # one volume, as load() reads it (lazy=True included)
                return load(source, options, **read)
            v = zarrstore.read(source, opts, step=k)
            return finish_step(v, "zarr", opts)

    elif fmt == "dicom":  # temporal phases: one step each
        phases = dicom.phases(Path(source))
        count, step, unit = len(phases.groups), phases.time_step, phases.time_unit

        def read_step(k: int) -> Volume:
            if count == 1 and read.get("lazy"):  # refused, in load()'s words
                return load(source, options, **read)
            # from the headers phases() read: a one-phase folder is not read twice
            return finish_step(dicom.read_phase(Path(source), phases, k, opts), "dicom", opts)

    else:
        count, step, unit = 1, None, None

        def read_step(k: int) -> Volume:
            return load(source, options, **read)

    if time_step is not None:
        step, unit = time_step, time_unit
    if step is not None and not (math.isfinite(step) and step > 0):
        step = None
    out = Series(
        count, read_step, name=name, time_step=step, time_unit=unit, refs=lambda k: (source, k)
    )
    out._read_args = (options, read)
    return out


def _options(options, read):
    """``options`` with :func:`mspp.load`'s keywords in it, as load puts them."""
    from dataclasses import replace

    from .io import ReadOptions

    missing = read.get("missing_chunks", "error")
    if missing not in ("error", "fill"):
        raise InputError(f"missing_chunks must be 'error' or 'fill', got {missing!r}")
    return replace(
        options or ReadOptions(),
        max_size=read.get("max_size"),
        max_bytes=read.get("max_bytes"),
        level=read.get("level"),
        missing_chunks=missing,
    )
