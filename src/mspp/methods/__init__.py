"""The registry of rendering methods that the CLI, the renderer, benchmarks and tests iterate.

A new method is one module with a :class:`~mspp.methods.base.Method` subclass and one entry here.
"""

from __future__ import annotations

from ..errors import InputError
from .base import Method
from .half_angle import HalfAngle
from .mspp import MSPP
from .mspp_fused import MSPPFused
from .view_aligned import MaximumIntensity, ViewAligned

METHODS: dict[str, Method] = {
    m.name: m for m in (ViewAligned(), HalfAngle(), MSPP(), MSPPFused(), MaximumIntensity())
}
"""Methods by name, in the order they are listed to users."""


def get_method(name: str) -> Method:
    """The method registered as ``name``; :class:`InputError` naming the choices otherwise."""
    try:
        return METHODS[name]
    except KeyError:
        raise InputError(f"unknown method {name!r}; choose one of {', '.join(METHODS)}") from None


__all__ = ["METHODS", "Method", "get_method"]
