"""Reading what ``mspp view`` shows: one volume, several files of a time series, or a folder of
volume files (sorted by name). Frames must share dims, so each new frame is written into the
volume texture already on the GPU (:meth:`mspp.gpu.targets.Targets.set_volume`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ..scene import Volume

# Files a folder of a time series is made of (a DICOM or TIFF folder is one volume instead).
SERIES_SUFFIXES = (".nrrd", ".nhdr", ".nii", ".nii.gz", ".npy", ".npz", ".vti", ".vtk", ".slc")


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
