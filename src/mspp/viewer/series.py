"""Reading what ``mspp view`` shows: one volume, several files of a time series, or a folder of
volume files (sorted by name). Frames must share dims, so each new frame is written into the
volume texture already on the GPU (:meth:`mspp.gpu.targets.Targets.set_volume`).

:class:`SeriesStep` names one time step to read where it is rendered (a Dask worker reads
its own step from the files, :mod:`mspp.distributed`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..scene import Volume
from ..series import SERIES_SUFFIXES


def series_paths(inputs: list[str]) -> list[str]:
    """The files of the series: the inputs themselves, or the volume files of one folder.

    A single folder that holds no files with :data:`SERIES_SUFFIXES` is one volume (a DICOM
    series or a TIFF stack) and is returned as it is.
    """
    if len(inputs) == 1 and Path(inputs[0]).is_dir():
        folder = Path(inputs[0])
        files = sorted(
            str(p)
            for p in folder.iterdir()
            if p.is_file() and p.name.lower().endswith(SERIES_SUFFIXES)
        )
        return files or inputs
    return list(inputs)


def load_series(args: argparse.Namespace) -> list[Volume]:
    """Read every frame with the shared input options (:func:`mspp.options.load_from_args`).

    Raises
    ------
    MsppError
        A frame cannot be read, or frames differ in dims.
    """
    from ..options import load_from_args

    frames: list[Volume] = []
    for path in series_paths(args.input):
        v = load_from_args(argparse.Namespace(**{**vars(args), "input": path}))
        if frames and v.dims != frames[0].dims:
            raise InputError(
                f"time series frames must have the same dims: {series_paths(args.input)[0]} is"
                f" {'x'.join(map(str, frames[0].dims))}, {path} is {'x'.join(map(str, v.dims))}"
            )
        frames.append(v)
    return frames


INPUT_OPTIONS = (
    "format",
    "dims",
    "dtype",
    "endian",
    "header_bytes",
    "spacing",
    "max_size",
    "max_memory",
)
"""The fields of :func:`mspp.options.add_input_arguments` that reading a file depends on."""


@dataclass(frozen=True)
class SeriesStep:
    """One time step as a file to read (small and picklable): read with the input options,
    then given the series' window, as :func:`load_series` and ``mspp view`` give it."""

    path: str
    options: tuple[tuple[str, object], ...]
    window: tuple[float, float]

    @classmethod
    def of(cls, path: str, args: argparse.Namespace, window) -> SeriesStep:
        opts = tuple((k, getattr(args, k, None)) for k in INPUT_OPTIONS)
        return cls(str(path), opts, tuple(float(x) for x in window))

    def load(self) -> Volume:
        from ..options import load_from_args

        args = argparse.Namespace(**dict(self.options), input=self.path)
        return load_from_args(args).with_window(self.window)
