"""Opaque surfaces in the volume's scene: meshes and the ground plane (plain state, no GL).

The paper's "combined with other polygonal algorithms": opaque triangle meshes and a ground
plane drawn with the volume. A :class:`Mesh` holds its triangles, an sRGB colour and a 4x4
transform into world space (the volume's box is centred at the origin with its largest side 1);
:meth:`Mesh.load` reads OBJ, PLY and STL files through trimesh. :class:`Ground` describes a
square plane under the box along the camera's up axis. :func:`scene_surfaces` turns both into
the world-space triangle soup the renderer uploads: per vertex a position, the flat face normal
and the linear colour.

How the renderer composites them with the volume and shadows them both ways is described in
:mod:`mspp.methods.common` (the geometry, caster and surface passes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .scene import _UP_FRAMES, Camera, Vec3, srgb_to_linear
from .settings import check_colour

__all__ = ["MESH_FORMATS", "Ground", "Mesh", "SurfaceSet", "mesh_transform", "scene_surfaces"]

MESH_FORMATS = (".obj", ".ply", ".stl")
"""File types :meth:`Mesh.load` reads."""


def mesh_transform(
    scale: float | Sequence[float] = 1.0,
    translate: Sequence[float] = (0.0, 0.0, 0.0),
    rotate: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """The 4x4 matrix ``T @ R @ S``: scale (one factor or three), then rotate by ``rotate``
    degrees about x, then y, then z, then translate.

    Raises :class:`InputError` for a zero, negative or non-finite scale.
    """
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    if not (np.all(np.isfinite(s)) and np.all(s > 0)):
        raise InputError(f"mesh scale must be positive, got {scale!r}")
    t = np.asarray(translate, dtype=np.float64)
    a = np.radians(np.asarray(rotate, dtype=np.float64))
    if t.shape != (3,) or a.shape != (3,) or not np.all(np.isfinite(np.r_[t, a])):
        raise InputError("mesh translation and rotation must be three finite numbers each")
    cx, cy, cz = np.cos(a)
    sx, sy, sz = np.sin(a)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx @ np.diag(s)
    m[:3, 3] = t
    return m


@dataclass(frozen=True, eq=False)
class Mesh:
    """An opaque triangle mesh.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (V, 3)
        Vertex positions in the mesh's own coordinates.
    faces : numpy.ndarray, shape (F, 3)
        Triangles as indices into ``vertices``.
    color : tuple of float
        sRGB albedo in [0, 1].
    transform : numpy.ndarray, shape (4, 4)
        Mesh -> world (column vectors; :func:`mesh_transform` builds one). World space is the
        volume's: the box centred at the origin, its largest side 1.
    name : str
        A label for messages (the file name when loaded).

    The arrays are copied and made read-only, so a mesh can be cached by identity.
    Surfaces are shaded flat (one normal per face) and lit from both sides.
    """

    vertices: np.ndarray
    faces: np.ndarray
    color: Vec3 = (0.8, 0.8, 0.8)
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "mesh"

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=np.float64)
        f = np.array(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise InputError(f"mesh {self.name}: vertices must be (V, 3), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError(f"mesh {self.name}: vertices must be finite")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.dtype.kind not in "iu":
            raise InputError(f"mesh {self.name}: faces must be (F, 3) integers, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise InputError(f"mesh {self.name}: face indices outside 0..{len(v) - 1}")
        m = np.array(self.transform, dtype=np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise InputError(f"mesh {self.name}: transform must be a finite 4x4 matrix")
        if abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise InputError(f"mesh {self.name}: transform is singular")
        for a in (v, f, m):
            a.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f.astype(np.int64))
        object.__setattr__(self, "transform", m)
        object.__setattr__(self, "color", check_colour(self.color, f"mesh {self.name} colour"))

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        color: Sequence[float] = (0.8, 0.8, 0.8),
        transform: np.ndarray | None = None,
    ) -> Mesh:
        """Read an OBJ, PLY or STL file (trimesh); a file of several parts becomes one mesh.

        Raises :class:`InputError` for a missing, unreadable or empty file.
        """
        import trimesh

        path = Path(path)
        if not path.is_file():
            raise InputError(f"mesh file not found: {path}")
        if path.suffix.lower() not in MESH_FORMATS:
            raise InputError(f"mesh {path}: expected one of {', '.join(MESH_FORMATS)}")
        try:
            tm = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many kinds for bad files
            raise InputError(f"cannot read mesh {path}: {exc}") from None
        faces = np.asarray(getattr(tm, "faces", np.zeros((0, 3))))
        if len(faces) == 0:
            raise InputError(f"mesh {path} has no triangles")
        return cls(
            np.asarray(tm.vertices),
            faces,
            color=tuple(color),
            transform=np.eye(4) if transform is None else transform,
            name=path.name,
        )

    @classmethod
    def quad(cls, corners: Sequence[Sequence[float]], **kw) -> Mesh:
        """A planar quadrilateral from its 4 corners in order (two triangles)."""
        return cls(np.asarray(corners, dtype=np.float64), [[0, 1, 2], [0, 2, 3]], **kw)

    @classmethod
    def box(cls, lo: Sequence[float], hi: Sequence[float], **kw) -> Mesh:
        """An axis-aligned box from corner ``lo`` to corner ``hi`` (12 triangles)."""
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
        v = np.where(bits == 1, hi, lo)
        quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
        f = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
        return cls(v, f, **kw)

    def world_vertices(self) -> np.ndarray:
        """Vertex positions in world space ``(V, 3)``."""
        return self.vertices @ self.transform[:3, :3].T + self.transform[:3, 3]


@dataclass(frozen=True)
class Ground:
    """A ground plane under the volume.

    The plane is perpendicular to the camera's up axis (:attr:`Camera.up`), ``gap`` below the
    box's lowest point along it, a square of half-side ``size`` centred under the box.

    Parameters
    ----------
    color : tuple of float
        sRGB albedo in [0, 1].
    gap : float
        Distance between the box and the plane (world units; the box's largest side is 1).
    size : float
        Half the side of the square.
    """

    color: Vec3 = (0.75, 0.75, 0.72)
    gap: float = 0.0
    size: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "color", check_colour(self.color, "ground colour"))
        if not (math.isfinite(self.gap) and 0.0 <= self.gap <= 100.0):
            raise InputError(f"ground gap must lie in [0, 100], got {self.gap!r}")
        if not (math.isfinite(self.size) and 0.0 < self.size <= 1000.0):
            raise InputError(f"ground size must lie in (0, 1000], got {self.size!r}")

    def frame(self, camera: Camera, extents: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(centre, normal, u, v)``: the square's centre, its upward unit normal and two
        unit axes in its plane (world space)."""
        axes = _UP_FRAMES[camera.up]  # rows: world right, up, back of the canonical frame
        normal = axes[1]
        k = int(np.argmax(np.abs(normal)))
        centre = -normal * (0.5 * float(extents[k]) + self.gap)
        return centre, normal, axes[0], axes[2]

    def mesh(self, camera: Camera, extents: np.ndarray) -> Mesh:
        """The square as a two-triangle :class:`Mesh` in world space."""
        c, _, u, v = self.frame(camera, extents)
        s = self.size
        corners = [c - s * u - s * v, c + s * u - s * v, c + s * u + s * v, c - s * u + s * v]
        return Mesh.quad(corners, color=self.color, name="ground")


@dataclass(frozen=True, eq=False)
class SurfaceSet:
    """What the renderer draws of the opaque surfaces of one frame.

    Attributes
    ----------
    records : numpy.ndarray
        The triangle soup, three records per triangle: ``p`` (world position), ``n`` (the flat
        unit face normal, zero for a degenerate face) and ``c`` (linear RGB), float32.
    caster_count : int
        The first ``caster_count`` records are the meshes, which cast shadows through the
        caster map; the ground follows (its shadow is computed analytically).
    lo, hi : numpy.ndarray
        World bounding box of all surfaces.
    caster_lo, caster_hi : numpy.ndarray
        World bounding box of the meshes (equal to ``lo, hi`` when there is no ground; empty
        when there are no meshes).
    ground : tuple or None
        ``(centre, normal, u, v, half_size)`` of the ground square.
    """

    records: np.ndarray
    caster_count: int
    lo: np.ndarray
    hi: np.ndarray
    caster_lo: np.ndarray
    caster_hi: np.ndarray
    ground: tuple | None = None


_RECORD = np.dtype([("p", "<f4", 3), ("n", "<f4", 3), ("c", "<f4", 3)])


def _soup(mesh: Mesh) -> np.ndarray:
    v = mesh.world_vertices()
    tri = v[mesh.faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-12, n / np.maximum(length, 1e-300), 0.0)
    rec = np.empty(3 * len(tri), dtype=_RECORD)
    rec["p"] = tri.reshape(-1, 3)
    rec["n"] = np.repeat(n, 3, axis=0)
    rec["c"] = srgb_to_linear(mesh.color)
    return rec


def scene_surfaces(
    meshes: Sequence[Mesh], ground: Ground | None, camera: Camera, extents: np.ndarray
) -> SurfaceSet | None:
    """The frame's surfaces as one triangle soup with bounds; None when there are none.
    ``meshes`` may also be a single :class:`Mesh`."""
    meshes = [meshes] if isinstance(meshes, Mesh) else list(meshes)
    for m in meshes:
        if not isinstance(m, Mesh):
            raise InputError(f"meshes must be mspp.Mesh objects, got {type(m).__name__}")
    if not meshes and ground is None:
        return None
    parts = [_soup(m) for m in meshes]
    caster_count = sum(len(p) for p in parts)
    g = None
    if ground is not None:
        parts.append(_soup(ground.mesh(camera, extents)))
        c, n, u, v = ground.frame(camera, extents)
        g = (c, n, u, v, float(ground.size))
    records = np.concatenate(parts)
    pts = records["p"].astype(np.float64)
    casters = pts[:caster_count]
    empty = np.zeros(3)
    return SurfaceSet(
        records,
        caster_count,
        pts.min(axis=0),
        pts.max(axis=0),
        casters.min(axis=0) if caster_count else empty,
        casters.max(axis=0) if caster_count else empty,
        g,
    )
