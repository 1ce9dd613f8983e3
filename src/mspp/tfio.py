"""Transfer functions to and from JSON: mspp's own schema, and ParaView's exported colour maps
(read through :mod:`mspp.paraview`).

mspp's schema (``--tf FILE.json``, the viewer's load / save)::

    {"name": "bone",
     "color": [[s, r, g, b], ...],       sRGB in [0, 1], s increasing in [0, 1]
     "opacity": [[s, a], ...],           a: opacity of one reference step
     "data_range": [lo, hi]}             optional: the data values s = 0 and s = 1 stand for

Kept apart from :mod:`mspp.scene`, which holds the :class:`~mspp.scene.TransferFunction` itself
and imports neither this module nor :mod:`mspp.paraview`.
"""

from __future__ import annotations

import json
from pathlib import Path

from .errors import InputError
from .io._base import read_json
from .paraview import from_paraview, is_paraview
from .scene import TransferFunction

__all__ = ["from_dict", "load", "save", "to_dict"]


def to_dict(tf: TransferFunction) -> dict:
    """The JSON schema: ``{"name", "color": [[s, r, g, b], ...], "opacity": [[s, a], ...]}``
    and, when set, ``"data_range": [lo, hi]``."""
    d = {
        "name": tf.name,
        "color": [list(p) for p in tf.color],
        "opacity": [list(p) for p in tf.opacity],
    }
    if tf.data_range is not None:
        d["data_range"] = list(tf.data_range)
    return d


def from_dict(d: dict | list) -> TransferFunction:
    """Build from the :func:`to_dict` schema, or from ParaView's exported colour map
    (:func:`mspp.paraview.from_paraview`).

    Raises
    ------
    InputError
        Neither schema, or values the :class:`TransferFunction` refuses.
    """
    if is_paraview(d):
        return from_paraview(d)
    if not isinstance(d, dict) or "color" not in d or "opacity" not in d:
        raise InputError('transfer function JSON needs "color" and "opacity" lists')
    try:
        return TransferFunction(
            color=d["color"],
            opacity=d["opacity"],
            name=str(d.get("name", "custom")),
            data_range=d.get("data_range"),
        )
    except InputError:
        raise
    except (TypeError, ValueError) as exc:
        raise InputError(f"transfer function JSON is malformed: {exc}") from None


def load(path: str | Path) -> TransferFunction:
    """Read a transfer function from a JSON file (the :func:`to_dict` schema, or ParaView's
    exported colour map)."""
    return from_dict(read_json(Path(path), "transfer function file"))


def save(tf: TransferFunction, path: str | Path) -> None:
    """Write ``tf`` as JSON in mspp's schema."""
    Path(path).write_text(json.dumps(to_dict(tf), indent=2) + "\n")
