"""The shader composer: ``#include``, explicit defines, shared constants and uniform blocks,
failing loudly.

A :class:`ShaderLibrary` reads ``.glsl`` files from a package folder (``importlib.resources``).
A file lists the defines it needs on a ``//! requires: A B`` line; composing without one of
them, or with a define no included file asks for, raises :class:`~mspp.errors.ShaderError`, so
a misspelt name cannot silently select the wrong code path. Every composed source starts with
the library's constants (``#define NAME value``: numbers defined once in Python) and its
uniform blocks' declarations (:class:`~mspp.gpu.block.UniformBlock`). Composed sources are
cached by name and defines.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from functools import lru_cache
from importlib import resources
from pathlib import Path

from ..errors import ShaderError
from .block import UniformBlock

GLSL_VERSION = "#version 430 core"

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_REQUIRES = re.compile(r"^\s*//!\s*requires:\s*(.*)$")


class ShaderLibrary:
    """Shader sources of one package folder, composed with shared constants and blocks.

    Parameters
    ----------
    package : str or Path
        Where the ``.glsl`` files are: ``importlib.resources.files(package) / folder``, or a
        directory ``package / folder``.
    folder : str
    constants : mapping of str to int or float
        Emitted as ``#define`` lines into every shader (a float as a GLSL float literal); a
        caller's define may not reuse a name.
    blocks : sequence of UniformBlock
        Declared in every shader (std140, fixed bindings).
    """

    def __init__(
        self,
        package: str,
        folder: str,
        constants: Mapping[str, int | float] | None = None,
        blocks: Sequence[UniformBlock] = (),
    ):
        self.package, self.folder = package, folder
        base = Path(package) if isinstance(package, Path) else resources.files(package)
        self.root = base.joinpath(folder)
        self.constants = dict(constants or {})
        self.blocks = tuple(blocks)
        lines = [f"#define {k} {_literal(v)}" for k, v in self.constants.items()]
        lines += [b.glsl() for b in self.blocks]
        self.prelude = "\n".join(lines)
        self._read = lru_cache(maxsize=None)(self._read_uncached)
        self._compose = lru_cache(maxsize=None)(self._compose_uncached)

    def _read_uncached(self, name: str) -> str:
        try:
            return self.root.joinpath(name).read_text()
        except FileNotFoundError:
            raise ShaderError(
                f"shader source {name!r} not found in {self.package}/{self.folder}"
            ) from None

    def _expand(self, name: str, seen: tuple, required: set[str], included: set[str]) -> str:
        if name in seen:
            raise ShaderError(f"shader include cycle: {' -> '.join((*seen, name))}")
        if name in included:  # each file once, like an include guard
            return ""
        included.add(name)
        out = []
        for line in self._read(name).splitlines():
            m = _INCLUDE.match(line)
            if m:
                out.append(self._expand(m.group(1), (*seen, name), required, included))
                continue
            r = _REQUIRES.match(line)
            if r:
                required.update(r.group(1).split())
            out.append(line)
        return "\n".join(out)

    def _compose_uncached(self, name: str, defines: tuple[tuple[str, str], ...]) -> str:
        required: set[str] = set()
        body = self._expand(name, (), required, set())
        given = {k for k, _ in defines}
        clash = sorted(given & set(self.constants))
        if clash:
            raise ShaderError(f"shader {name}: define(s) {', '.join(clash)} are constants")
        missing = sorted(required - given)
        if missing:
            raise ShaderError(f"shader {name} needs define(s) {', '.join(missing)}")
        unused = sorted(given - required)
        if unused:
            raise ShaderError(f"shader {name} does not use define(s) {', '.join(unused)}")
        header = "\n".join(f"#define {k} {v}" for k, v in defines)
        return f"{GLSL_VERSION}\n{header}\n{self.prelude}\n#line 1\n{body}\n"

    def compose(self, name: str, **defines: int | str) -> str:
        """The full source of shader file ``name`` with ``defines`` and its includes expanded."""
        return self._compose(name, tuple(sorted((k, str(v)) for k, v in defines.items())))

    def sources(self) -> dict[str, str]:
        """Every ``.glsl``, ``.vert``, ``.geom`` and ``.frag`` file of the folder, by name (raw
        text)."""
        return {
            p.name: p.read_text()
            for p in self.root.iterdir()
            if p.name.endswith((".glsl", ".vert", ".geom", ".frag"))
        }


def _literal(value) -> str:
    """A constant as GLSL source: an integer, or a float literal that reads back exactly."""
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".e") else text + ".0"
    return str(int(value))
