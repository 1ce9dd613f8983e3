"""NumPy ``.npy`` / ``.npz`` reader: the array is taken as ``[z][y][x]`` with unit spacing."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume


def read(path: Path) -> Volume:
    """Read a 3-D array from ``.npy`` (or the first array of a ``.npz``)."""
    try:
        obj = np.load(path, allow_pickle=False)
        if isinstance(obj, np.lib.npyio.NpzFile):
            with obj:
                if not obj.files:
                    raise InputError(f"{path} holds no arrays")
                data = obj[obj.files[0]]
        else:
            data = obj
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"cannot read NumPy file {path}: {exc}") from None
    if data.ndim != 3:
        raise InputError(f"{path} holds an array of shape {data.shape}; a volume needs 3-D")
    return Volume(data, name=path.name)
