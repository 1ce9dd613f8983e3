"""The small shader composer: ``#include`` and explicit defines, failing loudly.

Shader sources are ``.glsl`` files in ``mspp/gpu/shaders`` loaded with ``importlib.resources``.
A file lists the defines it needs on a ``//! requires: A B`` line; composing without one of them,
or with a define no included file asks for, raises :class:`~mspp.errors.ShaderError`, so a
misspelt name cannot silently select the wrong code path. Composed sources are cached by name
and defines.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

from ..errors import ShaderError

GLSL_VERSION = "#version 430 core"

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_REQUIRES = re.compile(r"^\s*//!\s*requires:\s*(.*)$")


@lru_cache(maxsize=None)
def _read(name: str) -> str:
    try:
        return resources.files("mspp.gpu").joinpath("shaders", name).read_text()
    except FileNotFoundError:
        raise ShaderError(f"shader source {name!r} not found in mspp/gpu/shaders") from None


def _expand(name: str, seen: tuple[str, ...], required: set[str], included: set[str]) -> str:
    if name in seen:
        raise ShaderError(f"shader include cycle: {' -> '.join((*seen, name))}")
    if name in included:  # each file once, like an include guard
        return ""
    included.add(name)
    out = []
    for line in _read(name).splitlines():
        m = _INCLUDE.match(line)
        if m:
            out.append(_expand(m.group(1), (*seen, name), required, included))
            continue
        r = _REQUIRES.match(line)
        if r:
            required.update(r.group(1).split())
        out.append(line)
    return "\n".join(out)


@lru_cache(maxsize=None)
def _compose(name: str, defines: tuple[tuple[str, str], ...]) -> str:
    required: set[str] = set()
    body = _expand(name, (), required, set())
    given = {k for k, _ in defines}
    missing = sorted(required - given)
    if missing:
        raise ShaderError(f"shader {name} needs define(s) {', '.join(missing)}")
    unused = sorted(given - required)
    if unused:
        raise ShaderError(f"shader {name} does not use define(s) {', '.join(unused)}")
    header = "\n".join(f"#define {k} {v}" for k, v in defines)
    return f"{GLSL_VERSION}\n{header}\n#line 1\n{body}\n"


def compose(name: str, **defines: int | str) -> str:
    """The full source of shader file ``name`` with ``defines`` and its includes expanded."""
    return _compose(name, tuple(sorted((k, str(v)) for k, v in defines.items())))
