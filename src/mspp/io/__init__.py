"""Reading volumes: one reader module per format and :func:`load`, which picks one.

Readers return a :class:`~mspp.scene.Volume` with data ``[z][y][x]`` and spacing ``(sx, sy, sz)``
and raise :class:`~mspp.errors.InputError` for anything they cannot read.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..errors import InputError
from ..scene import Volume
from . import npy, nrrd

READERS: dict[str, Callable[[Path], Volume]] = {
    ".nrrd": nrrd.read,
    ".nhdr": nrrd.read,
    ".npy": npy.read,
    ".npz": npy.read,
}
"""Readers by file extension (lower case)."""


def load(path: str | Path) -> Volume:
    """Read a volume file; the format is chosen by extension.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.nrrd`` / ``.nhdr`` (NRRD) or ``.npy`` / ``.npz`` (NumPy) file.

    Returns
    -------
    Volume

    Raises
    ------
    InputError
        Missing file, unknown format, or data that cannot be read.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"input not found: {path}")
    if path.is_dir():
        raise InputError(f"input is a directory, not a volume file: {path}")
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(
            f"unknown volume format {path.suffix or '(no extension)'!r} for {path}; "
            f"supported: {', '.join(READERS)}"
        )
    return reader(path)


__all__ = ["READERS", "load"]
