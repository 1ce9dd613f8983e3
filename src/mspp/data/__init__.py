"""The embedded default dataset (a BSD-3 VTK volume; see LICENSE-DATA.txt here)."""

from __future__ import annotations

from importlib import resources

from ..scene import Volume

DEFAULT_NAME = "headsq_quarter.nrrd"


def default_path():
    """Path of the embedded default dataset file."""
    return resources.files("mspp.data").joinpath(DEFAULT_NAME)


def default_volume() -> Volume:
    """The embedded default dataset as a :class:`~mspp.scene.Volume`."""
    from ..io import load

    with resources.as_file(default_path()) as p:
        return load(p)
