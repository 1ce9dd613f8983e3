"""NRRD reader (pynrrd): attached and detached headers, spacing from the header."""

from __future__ import annotations

from pathlib import Path

import nrrd
import numpy as np

from ..errors import InputError
from ..scene import Volume


def spacing_from_header(header: dict) -> tuple[float, float, float]:
    """Voxel spacing ``(sx, sy, sz)`` from ``space directions`` or ``spacings`` (else 1)."""
    dirs = header.get("space directions")
    if dirs is not None:
        rows = [np.asarray(r, dtype=float) for r in dirs]
        rows = [r for r in rows if r.ndim == 1 and np.all(np.isfinite(r))]  # skip 'none' axes
        if len(rows) == 3:
            return tuple(float(np.linalg.norm(r)) or 1.0 for r in rows)
    sp = header.get("spacings")
    if sp is not None and len(sp) == 3 and all(np.isfinite(sp)):
        return tuple(float(abs(x)) or 1.0 for x in sp)
    return (1.0, 1.0, 1.0)


def read(path: Path) -> Volume:
    """Read a ``.nrrd`` or ``.nhdr`` file as a :class:`Volume`."""
    try:
        data, header = nrrd.read(str(path), index_order="C")
    except Exception as exc:  # pynrrd raises NRRDError, ValueError, OSError, zlib errors...
        raise InputError(f"cannot read NRRD {path}: {exc}") from None
    if data.ndim != 3:
        raise InputError(f"NRRD {path} has {data.ndim} dimensions; a volume needs 3")
    return Volume(data, spacing=spacing_from_header(header), name=path.name)
