"""A std140 uniform block declared once in Python: its GLSL declaration and its packed bytes.

A :class:`UniformBlock` is a list of ``(name, GLSL type, comment)`` fields. From it come the
GLSL text every shader is composed with (``layout(std140, binding = B) uniform Name {...};``, so
the members are read by their own names) and a NumPy structured dtype with the std140 offsets,
so the values of a frame are packed into one buffer upload. :meth:`UniformBlock.pack` refuses a
missing or an unknown name: a value cannot silently stay zero, nor be provided for nothing.

std140 (OpenGL 4.6 core spec §7.6.2.2): scalars align to 4 bytes, ``vec2`` to 8, ``vec3`` and
``vec4`` to 16 (a ``vec3`` occupies 12, so a scalar can follow it in the same 16 bytes),
``mat4`` is four ``vec4`` columns, ``vec4[N]`` N consecutive ``vec4``; ``double`` aligns to 8,
``dvec2`` to 16, ``dvec3`` to 32 (occupying 24); the block's size is rounded up to 16.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import ShaderError

# GLSL type: (NumPy base type, shape, base alignment in bytes)
_TYPES = {
    "float": ("<f4", (), 4),
    "int": ("<i4", (), 4),
    "vec2": ("<f4", (2,), 8),
    "vec3": ("<f4", (3,), 16),
    "vec4": ("<f4", (4,), 16),
    "ivec2": ("<i4", (2,), 8),
    "mat4": ("<f4", (4, 4), 16),
    "double": ("<f8", (), 8),
    "dvec2": ("<f8", (2,), 16),
    "dvec3": ("<f8", (3,), 32),
}


def _type(block: str, field: str, gtype: str) -> tuple[str, tuple[int, ...], int]:
    """A member's NumPy base type, shape and base alignment; ``vec4[N]`` is an array of N
    ``vec4`` (std140: stride 16, so it packs as a ``(N, 4)`` array)."""
    if gtype.startswith("vec4[") and gtype.endswith("]") and gtype[5:-1].isdigit():
        count = int(gtype[5:-1])
        if count > 0:
            return "<f4", (count, 4), 16
    if gtype not in _TYPES:
        raise ShaderError(f"uniform block {block}: unsupported type {gtype} of {field}")
    return _TYPES[gtype]


class UniformBlock:
    """A std140 uniform block.

    Parameters
    ----------
    name : str
        The block's GLSL name.
    binding : int
        Its uniform-buffer binding point, fixed in the GLSL declaration.
    fields : sequence of (str, str, str)
        ``(member name, GLSL type, comment)`` in declaration order.
    """

    def __init__(self, name: str, binding: int, fields: Sequence[tuple[str, str, str]]):
        self.name = name
        self.binding = binding
        self.fields = tuple(fields)
        names, formats, offsets = [], [], []
        offset = 0
        for fname, gtype, _ in self.fields:
            base, shape, align = _type(name, fname, gtype)
            offset = -(-offset // align) * align
            names.append(fname)
            formats.append((base, shape) if shape else base)
            offsets.append(offset)
            offset += int(np.dtype((base, shape)).itemsize if shape else np.dtype(base).itemsize)
        if len(set(names)) != len(names):
            raise ShaderError(f"uniform block {name}: a member is declared twice")
        self.size = -(-offset // 16) * 16
        self.dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": self.size}
        )
        self._types = {f: t for f, t, _ in self.fields}
        self._mats = frozenset(f for f, t, _ in self.fields if t == "mat4")

    @property
    def names(self) -> tuple[str, ...]:
        """The member names in declaration order."""
        return self.dtype.names

    def glsl(self) -> str:
        """The GLSL declaration (members at global scope, read by their own names)."""
        width = max(len(f"{t} {n};") for n, t, _ in self.fields)
        lines = [f"layout(std140, binding = {self.binding}) uniform {self.name} {{"]
        for fname, gtype, comment in self.fields:
            decl = f"{gtype} {fname};"
            lines.append(f"    {decl:<{width}}  // {comment}" if comment else f"    {decl}")
        lines.append("};")
        return "\n".join(lines)

    def pack(self, values: Mapping[str, object]) -> bytes:
        """The block's bytes for ``values`` (every member, by name; a ``mat4`` as a row-major
        4x4 array, transposed here to GL's column-major order)."""
        given, declared = set(values), set(self.names)
        if given != declared:
            missing, unknown = sorted(declared - given), sorted(given - declared)
            parts = []
            if missing:
                parts.append(f"no value for {', '.join(missing)}")
            if unknown:
                parts.append(f"{', '.join(unknown)} not declared")
            raise ShaderError(f"uniform block {self.name}: {'; '.join(parts)}")
        rec = np.zeros((), dtype=self.dtype)
        mats = self._mats
        for fname, value in values.items():
            # a number or a sequence goes in as it is (cast to the member's type as through
            # float64: the same values); a matrix transposed
            rec[fname] = np.asarray(value, dtype=np.float64).T if fname in mats else value
        return rec.tobytes()

    def unpack(self, data: bytes) -> dict[str, np.ndarray]:
        """The values packed in ``data`` (matrices row-major again), for inspection."""
        rec = np.frombuffer(data, dtype=self.dtype, count=1)[0]
        out = {}
        for fname in self.names:
            v = np.array(rec[fname])
            out[fname] = v.T if self._types[fname] == "mat4" else v
        return out
