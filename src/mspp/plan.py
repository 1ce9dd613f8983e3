"""The frame plan: everything a frame draws, as data (NumPy, GL-free, picklable).

A :class:`FramePlan` holds the frame's setup (:class:`Frame`: slice stack, groups, matrices,
sizes), the packed frame constants (one std140 block, :data:`mspp.frame.FRAME`), the
resources the passes need (textures and framebuffers by role, as
:class:`~mspp.gpu.resources.TextureSpec` / :class:`~mspp.gpu.resources.FramebufferSpec`), the
vertex data to upload, and an ordered command list. A command is one row of
:attr:`FramePlan.rows`: which :class:`Pass` template (target, program, blend, the textures it
reads), which slices or group it covers and which vertex range it draws. The methods
(:mod:`mspp.methods`) emit the commands through a :class:`PlanBuilder`;
:mod:`mspp.planner` builds the whole plan; :class:`mspp.gpu.executor.Executor` replays it on a
GL context. :attr:`FramePlan.commands` decodes the rows for reading.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .bricks import BrickLayout
from .geometry import SliceStack
from .gpu.specs import FramebufferSpec, TextureSpec
from .mesh import SurfaceSet
from .recent import Recent

__all__ = [
    "BrickPlan",
    "Command",
    "Emission",
    "Frame",
    "FramePlan",
    "Pass",
    "PlanBuilder",
    "Program",
    "VertexData",
    "VolumeInfo",
]


@dataclass(frozen=True)
class Program:
    """A shader program by reference: its vertex, optional geometry and fragment files and
    their defines."""

    vert: str
    frag: str
    defines: tuple[tuple[str, int | str], ...] = ()
    vert_defines: tuple[tuple[str, int | str], ...] = ()
    geom: str | None = None
    geom_defines: tuple[tuple[str, int | str], ...] = ()

    @classmethod
    def of(
        cls,
        vert: str,
        frag: str,
        vert_defines: dict | None = None,
        geom: tuple[str, dict | None] | None = None,
        **defines,
    ) -> Program:
        """``Program.of("slice.vert", "eye.frag", {"SPACE": 0}, SHADOW=1, ...)``; ``geom``:
        a geometry shader and its defines, ``("slab.geom", {"SPACE": 0, ...})``."""
        v = tuple(sorted((vert_defines or {}).items()))
        name, g = (None, ()) if geom is None else (geom[0], tuple(sorted((geom[1] or {}).items())))
        return cls(vert, frag, tuple(sorted(defines.items())), v, name, g)

    def __str__(self) -> str:
        d = ", ".join(f"{k}={v}" for k, v in self.defines)
        stages = self.vert if self.geom is None else f"{self.vert}+{self.geom}"
        return f"{stages}+{self.frag}({d})"


@dataclass(frozen=True)
class Pass:
    """A pass template: what a command binds and draws (the rows say which range).

    Attributes
    ----------
    kind : str
        What the pass is, for statistics (``eye``, ``light``, ``light-mrt``, ``attenuation``,
        ``blur``, ``fused-light``, ``fused-eye``, ``caster``, ``geometry``, ``surface``,
        ``resolve``) or ``clear`` for a clear outside any pass.
    target : str
        The framebuffer drawn into (or cleared).
    program : Program or None
        None for a clear.
    geometry : str
        The vertex data drawn (a key of :attr:`FramePlan.vertices`) or ``fullscreen`` (one
        triangle per command, from vertex ``3 * group``).
    blend : str or None
        A blend state name (``under``, ``over``, ``multiply``, ``add``, ``max``) or None.
    depth : bool
        Depth test (``<``) against the target's depth.
    textures : tuple of (int, str)
        ``(binding, texture role)`` the pass reads besides the frame's own
        (:attr:`FramePlan.frame_textures`); exactly the samplers its program declares.
    images : tuple of (int, str, str)
        ``(image unit, texture role, access)`` with access ``r``, ``w`` or ``rw``.
    clear : tuple of float or None
        Clear the whole target's colour to this at the start of the pass, or, for a
        ``clear`` command, the value. (Whole: a full clear is the fast path everywhere; a
        scissored one is a quad draw on llvmpipe, 27 us at 8x8 against 1 us.)
    clear_depth : float or None
        Also clear the depth to this.
    barrier : bool
        Issue a memory barrier after the draw (image stores that later passes read).
    """

    kind: str
    target: str
    program: Program | None = None
    geometry: str = "slices"
    blend: str | None = None
    depth: bool = False
    textures: tuple[tuple[int, str], ...] = ()
    images: tuple[tuple[int, str, str], ...] = ()
    clear: tuple[float, ...] | None = None
    clear_depth: float | None = None
    barrier: bool = False


@dataclass(frozen=True)
class VertexData:
    """A vertex buffer's content: records and their attributes ``(name, format)``; ``key``
    (hashable) lets an executor skip re-uploading content it already holds. ``records`` None
    (and no attributes): no buffer, the vertex shader makes the vertices from ``gl_VertexID``
    (slice polygons cut in slice.vert)."""

    records: np.ndarray | None
    attributes: tuple[tuple[str, str], ...]
    key: object = None


@dataclass(frozen=True)
class Command:
    """One decoded row of :attr:`FramePlan.rows`."""

    kind: str
    target: str
    program: Program | None
    start: int  # first slice (or group, for full-screen group passes)
    stop: int  # one past the last slice
    first: int  # first vertex drawn
    count: int  # vertices drawn


ROW = np.dtype(
    [
        ("template", "<i4"),
        ("start", "<i4"),
        ("stop", "<i4"),
        ("first", "<i8"),
        ("count", "<i8"),
    ]
)
"""A command: its :class:`Pass` template, slice range and vertex range."""


@dataclass(frozen=True, eq=False)
class VolumeInfo:
    """What planning needs to know of a volume, without its voxels.

    Attributes
    ----------
    key : object
        Identifies the voxel data an executor must hold (the renderer passes the data itself).
    dims : tuple of int
        ``(nx, ny, nz)``.
    extents : numpy.ndarray
        Box size in world units (largest 1).
    reference_step : float
        ``d0 = 1 / max(dims)``.
    window : tuple of float
        The value window mapped onto ``s in [0, 1]``.
    value_map : tuple of float
        ``s = texel * value_map[0] + value_map[1]``.
    texture : TextureSpec
        The 3-D texture the voxels go into.
    masked : bool
        The texture carries a validity channel (NaN / Inf voxels).
    blocks : tuple of numpy.ndarray or None
        Per-block min and max (:func:`mspp.emptyspace.block_min_max`) for empty-space skipping.
    cache : dict
        Where planning keeps what it derives from the data and may reuse for the same data
        (the occupancy grid of a transfer function and window); a renderer passes one per data
        array.
    layout : BrickLayout or None
        How the volume is bricked (:mod:`mspp.bricks`); None: one texture.
    """

    key: object
    dims: tuple[int, int, int]
    extents: np.ndarray
    reference_step: float
    window: tuple[float, float]
    value_map: tuple[float, float]
    texture: TextureSpec
    masked: bool = False
    blocks: tuple[np.ndarray, np.ndarray] | None = None
    cache: dict = field(default_factory=dict, repr=False)
    layout: BrickLayout | None = None


@dataclass(frozen=True)
class BrickPlan:
    """A bricked frame's volume (ALGORITHMS.md §9): the layout, the bricks the frame needs
    resident (flat indices, increasing: what its transfer function does not make empty, and
    their surroundings within a slab's reach) and the atlas's slots per axis. The executor
    puts each needed brick into a slot of the ``volume`` texture (the atlas) and writes the
    ``bricks`` table texture (each brick's offset into it). When the memory budget holds fewer
    slots than bricks are needed, ``schedule`` says before which rows which bricks must be
    resident: the bricks stream through the atlas within the frame (least recently used
    slots reused first)."""

    layout: BrickLayout
    needed: np.ndarray
    slots: tuple[int, int, int]
    schedule: tuple | None = None  # streaming: ((row index, brick indices), ...)

    @property
    def capacity(self) -> int:
        return int(np.prod(self.slots))


@dataclass(frozen=True, eq=False)
class Frame:
    """A frame's setup, computed before its passes (ALGORITHMS.md §3-7): what the methods'
    pass emitters read."""

    method: str
    size: tuple[int, int]
    light_size: int
    precision: str
    shadows: bool  # shadows on (and the method casts them)
    n: int  # slices per group
    stack: SliceStack
    groups: np.ndarray  # (G, 2) slice ranges [start, stop) in processing order
    eye_vp: np.ndarray
    light_vp: np.ndarray
    extent: np.ndarray
    composite: int
    shading: int  # 0: none, 1: Blinn-Phong
    tinted: int  # 1: a non-grey shadow tint
    blur_radius: float  # translucency: light-buffer blur per group carried, texels (0: none)
    skip_empty: bool
    early_termination: float
    point_light: bool
    surfaces: SurfaceSet | None = None
    surface_shadows: bool = False  # surfaces shadowed by and shadowing the volume
    occluders: int = 0  # mspp.frame.Occluders flags: what blocks the light
    caster_vp: np.ndarray | None = None
    transparent: bool = False  # the resolve leaves the background out (alpha: the opacity)
    preintegrate: bool = False  # samples classify slabs (the PREINT define, common.glsl)
    bricked: bool = False  # the volume is a brick atlas (the BRICKED define, common.glsl)
    sort_last: bool = False  # a rank's share of a sort-last frame (SORT_LAST, clip.glsl)
    masked: bool = False  # .r is value * validity, .g validity (the MASKED define, common.glsl)
    clipping: bool = False  # a crop or clip planes (the CLIPPING define, clip.glsl)
    light_volume: bool = False  # eye samples read the light volume (mspp.lightvolume)

    @property
    def blur(self) -> bool:
        return self.blur_radius > 0

    def sampling_defines(self, clip: bool = True) -> dict[str, int]:
        """The defines of a program that samples the volume (common.glsl: ``PREINT``,
        ``BRICKED``, ``MASKED``; with ``clip``, clip.glsl's ``SORT_LAST`` and ``CLIPPING``):
        what the frame keeps fixed, compiled in rather than read from the frame block."""
        out = {
            "PREINT": int(self.preintegrate),
            "BRICKED": int(self.bricked),
            "MASKED": int(self.masked),
        }
        if clip:
            out |= {"SORT_LAST": int(self.sort_last), "CLIPPING": int(self.clipping)}
        return out

    @property
    def float_format(self) -> str:
        """The moderngl dtype of the eye and light buffers."""
        return "f4" if self.precision == "float32" else "f2"


_COUNTS = Recent(16)
""":meth:`FramePlan.counts` of recent command lists, by their rows' bytes and their templates'
identities (the templates held with the counts)."""


@dataclass(eq=False)
class FramePlan:
    """One frame, planned. See the module docstring.

    Attributes
    ----------
    frame : Frame
        The setup.
    uniforms : bytes
        The frame constants, packed as :data:`mspp.frame.FRAME`.
    textures, framebuffers : dict
        The resources by role / name.
    vertices : dict of str to VertexData
        Vertex buffers by name (``slices`` always).
    data : dict of str to (numpy.ndarray, object)
        Texture contents by role, with a key (unchanged key: nothing to upload).
    external : dict of str to object
        Texture roles whose content the caller provides at execution, with its key (the
        volume's voxels).
    frame_textures : tuple of (int, str)
        Bound once for the whole frame.
    passes : tuple of Pass
        The templates the rows refer to.
    rows : numpy.ndarray
        The commands in order (:data:`ROW`).
    output : str
        The framebuffer holding the final 8-bit sRGB image.
    light_result : str or None
        The texture role holding the final light attenuation (None without shadows).
    bricks : BrickPlan or None
        A bricked volume: which bricks go into the atlas (the ``volume`` role).
    derived : dict of str to (object, FramePlan)
        Texture roles whose content another plan computes, with the key of that content: the
        executor runs that plan first when the texture does not hold the key (the light
        volume, :mod:`mspp.lightvolume`).
    """

    frame: Frame
    uniforms: bytes
    textures: dict[str, TextureSpec]
    framebuffers: dict[str, FramebufferSpec]
    vertices: dict[str, VertexData]
    data: dict[str, tuple[np.ndarray, object]]
    external: dict[str, object]
    frame_textures: tuple[tuple[int, str], ...]
    passes: tuple[Pass, ...]
    rows: np.ndarray
    output: str
    light_result: str | None = None
    meta: dict = field(default_factory=dict)
    bricks: BrickPlan | None = None
    derived: dict = field(default_factory=dict)

    @property
    def commands(self) -> list[Command]:
        """The rows decoded, in order."""
        out = []
        for r in self.rows.tolist():
            t, start, stop, first, count = r
            p = self.passes[t]
            out.append(Command(p.kind, p.target, p.program, start, stop, first, count))
        return out

    def _is_pass(self) -> np.ndarray:
        kinds = np.array([p.program is not None for p in self.passes])
        return kinds[self.rows["template"]] if len(self.rows) else np.zeros(0, bool)

    @property
    def pass_count(self) -> int:
        """Passes: one target bound with one state and drawn into (clears are not passes)."""
        return int(self._is_pass().sum())

    @property
    def draw_calls(self) -> int:
        """Draw calls: passes that draw at least one vertex."""
        return int((self._is_pass() & (self.rows["count"] > 0)).sum())

    @property
    def target_switches(self) -> int:
        """Times the bound framebuffer changes from one pass to the next (the first counts)."""
        rows = self.rows[self._is_pass()]
        if not len(rows):
            return 0
        names = np.array([p.target for p in self.passes], dtype=object)[rows["template"]]
        return 1 + int(np.count_nonzero(names[1:] != names[:-1]))

    def counts(self) -> tuple[int, int, int]:
        """``(pass_count, draw_calls, target_switches)`` at once, as the three properties
        give them; remembered for the last few command lists (:data:`_COUNTS`), since the
        next views of a scene replay the same rows with the same templates."""
        passes = self.passes
        key = (self.rows.tobytes(), tuple(map(id, passes)))
        hit = _COUNTS.get(key)
        if hit is None:  # the templates are held with the counts: their ids stay theirs
            hit = (passes, (self.pass_count, self.draw_calls, self.target_switches))
            _COUNTS.put(key, hit)
        return hit[1]

    def describe(self) -> str:
        """A readable listing of the commands (one line each)."""
        lines = []
        for c in self.commands:
            prog = "" if c.program is None else f" {c.program}"
            lines.append(
                f"{c.kind:<12} -> {c.target:<14} slices {c.start}..{c.stop}"
                f" vertices {c.first}+{c.count}{prog}"
            )
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class Emission:
    """The declarations and commands a frame's passes added to a :class:`PlanBuilder`
    (:meth:`PlanBuilder.recorded`): what :func:`mspp.planner.plan_frame` reuses for the next
    frame whose passes depend on nothing else that differs (another view of the same scene)."""

    textures: tuple
    framebuffers: tuple
    vertices: tuple
    frame_textures: tuple
    passes: tuple
    chunks: tuple  # ROW arrays, never written (finish concatenates them into a new one)
    light_result: str | None


class GroupRows:
    """The commands of a sequence of groups (or slices), one column per pass of a group.

    ``rows = b.groups(starts, stops)``; each :meth:`column` adds one pass to every group (its
    template a scalar or one per group, its vertex range likewise); :meth:`emit`
    appends them group by group: group 0's passes in column order, then group 1's...
    """

    def __init__(self, b: PlanBuilder, start, stop):
        self.b = b
        self.start = np.asarray(start, dtype=np.int64)
        self.stop = np.asarray(stop, dtype=np.int64)
        self._cols: list[tuple] = []

    def column(self, template, first=-1, count=0, keep=True) -> GroupRows:
        self._cols.append((template, first, count, keep))
        return self

    def emit(self) -> None:
        if not self._cols:
            return
        n, k = len(self.start), len(self._cols)
        # (groups, passes) arrays filled column by column (a scalar or one value per group)
        t, first, count = (np.empty((n, k), dtype=np.int64) for _ in range(3))
        keep = np.empty((n, k), dtype=bool)
        for j, (tj, fj, cj, kj) in enumerate(self._cols):
            t[:, j], first[:, j], count[:, j], keep[:, j] = tj, fj, cj, kj
        start = self.start[:, None]
        self.b.add_rows(t, start, self.stop[:, None], first, count, keep)


class PlanBuilder:
    """Collects a frame's resources and commands; :meth:`finish` makes the :class:`FramePlan`.

    Templates are interned (:meth:`template`): emitting a command is appending a row.
    """

    def __init__(self, frame: Frame):
        self.frame = frame
        self.textures: dict[str, TextureSpec] = {}
        self.framebuffers: dict[str, FramebufferSpec] = {}
        self.vertices: dict[str, VertexData] = {}
        self.data: dict[str, tuple[np.ndarray, object]] = {}
        self.external: dict[str, object] = {}
        self.frame_textures: list[tuple[int, str]] = []
        self._passes: list[Pass] = []
        self._index: dict[Pass, int] = {}
        self._rows: list[tuple[int, int, int, int, int, int]] = []  # not yet in a chunk
        self._chunks: list[np.ndarray] = []
        self.light_result: str | None = None
        self.meta: dict = {}
        self.bricks: BrickPlan | None = None
        self.derived: dict = {}

    # -- resources ---------------------------------------------------------------------------

    def texture(self, role: str, spec: TextureSpec) -> str:
        """Declare texture ``role``; declaring it again must give the same spec."""
        old = self.textures.setdefault(role, spec)
        if old != spec:
            raise ValueError(f"texture {role!r} declared twice, as {old} and {spec}")
        return role

    def framebuffer(
        self,
        name: str,
        color: Sequence[str],
        depth: str | None = None,
        depth_mask: bool = True,
    ) -> str:
        """Declare framebuffer ``name`` over declared textures."""
        for role in (*color, *([depth] if depth else [])):
            if role not in self.textures:
                raise ValueError(f"framebuffer {name!r}: texture {role!r} is not declared")
        spec = FramebufferSpec(tuple(color), depth, depth_mask)
        old = self.framebuffers.setdefault(name, spec)
        if old != spec:
            raise ValueError(f"framebuffer {name!r} declared twice")
        return name

    def vertex_data(self, name: str, records: np.ndarray, attributes, key=None) -> None:
        self.vertices[name] = VertexData(records, tuple(attributes), key)

    # -- commands ----------------------------------------------------------------------------

    def template(self, p: Pass) -> int:
        """The index of template ``p`` (added on first use)."""
        i = self._index.get(p)
        if i is None:
            if p.target not in self.framebuffers:
                raise ValueError(f"pass {p.kind}: framebuffer {p.target!r} is not declared")
            i = self._index[p] = len(self._passes)
            self._passes.append(p)
        return i

    def add(
        self,
        template: int,
        start: int = 0,
        stop: int = 0,
        first: int = -1,
        count: int = 0,
    ) -> None:
        """Append a command. For ``slices`` geometry leave ``first`` at -1: the vertex range of
        slices ``start..stop-1`` is filled in by :meth:`finish`."""
        self._rows.append((template, start, stop, first, count))

    def add_rows(
        self,
        template,
        start,
        stop,
        first=-1,
        count=0,
        keep=None,
    ) -> None:
        """Append many commands at once: each argument an array (or scalar) broadcast to a
        common shape, taken in row-major order (e.g. ``(groups, passes per group)``);
        ``keep`` (bool, same shape) drops commands. As :meth:`add` otherwise."""
        cols = (template, start, stop, first, count)
        shape = np.broadcast_shapes(*(np.shape(c) for c in cols))
        rows = np.empty(shape, dtype=ROW)
        for name, c in zip(ROW.names, cols, strict=True):
            rows[name] = c  # broadcast as it is assigned
        rows = rows.ravel()
        mask = None if keep is None else np.broadcast_to(keep, shape).ravel()
        self._flush()
        self._chunks.append(rows if mask is None else rows[mask])

    def groups(self, start, stop) -> GroupRows:
        """Commands emitted group by group: see :class:`GroupRows`."""
        return GroupRows(self, start, stop)

    def _flush(self) -> None:
        if self._rows:
            self._chunks.append(np.array(self._rows, dtype=ROW))
            self._rows = []

    def clear(self, target: str, value: Sequence[float], depth: float | None = None) -> None:
        """A clear of a whole framebuffer outside any pass."""
        self.add(self.template(Pass("clear", target, clear=tuple(value), clear_depth=depth)))

    # -- a recorded emission -----------------------------------------------------------------

    def mark(self) -> tuple[int, int, int, int]:
        """Where the builder stands (before the passes are emitted): :meth:`recorded` takes
        what was declared and emitted since."""
        if self._passes or self._rows or self._chunks:
            raise ValueError("mark() before any command is emitted")
        return (
            len(self.textures),
            len(self.framebuffers),
            len(self.vertices),
            len(self.frame_textures),
        )

    def recorded(self, mark: tuple[int, int, int, int]) -> Emission:
        """What was declared and emitted since ``mark``: replayed onto a builder at the same
        mark (:meth:`replay`) it leaves it as this one is."""
        self._flush()
        for chunk in self._chunks:
            chunk.setflags(write=False)
        t, f, v, ft = mark
        return Emission(
            tuple(list(self.textures.items())[t:]),
            tuple(list(self.framebuffers.items())[f:]),
            tuple(list(self.vertices.items())[v:]),
            tuple(self.frame_textures[ft:]),
            tuple(self._passes),
            tuple(self._chunks),
            self.light_result,
        )

    def replay(self, e: Emission) -> None:
        """Declare and emit what :meth:`recorded` recorded (the builder at the same mark)."""
        for role, spec in e.textures:
            self.texture(role, spec)
        self.framebuffers.update(e.framebuffers)
        self.vertices.update(e.vertices)
        self.frame_textures.extend(e.frame_textures)
        self._passes = list(e.passes)
        self._index = {p: i for i, p in enumerate(e.passes)}
        self._chunks = list(e.chunks)
        self.light_result = e.light_result

    # -- result ------------------------------------------------------------------------------

    def finish(self, uniforms: bytes, output: str) -> FramePlan:
        self._flush()
        rows = np.concatenate(self._chunks) if self._chunks else np.zeros(0, dtype=ROW)
        if len(rows):
            slices = np.array(
                [p.geometry == "slices" and p.program is not None for p in self._passes]
            )
            fill = slices[rows["template"]] & (rows["first"] < 0)
            first = self.frame.stack.first
            a, b = first[rows["start"][fill]], first[rows["stop"][fill]]
            rows["first"][fill] = a
            rows["count"][fill] = b - a
            rows["first"][rows["first"] < 0] = 0
        return FramePlan(
            frame=self.frame,
            uniforms=uniforms,
            textures=dict(self.textures),
            framebuffers=dict(self.framebuffers),
            # vertex data that no pass draws is not uploaded (fused MSPP draws no slices)
            vertices={
                k: v for k, v in self.vertices.items() if any(p.geometry == k for p in self._passes)
            },
            data=dict(self.data),
            external=dict(self.external),
            frame_textures=tuple(self.frame_textures),
            passes=tuple(self._passes),
            rows=rows,
            output=output,
            light_result=self.light_result,
            meta=dict(self.meta),
            bricks=self.bricks,
            derived=dict(self.derived),
        )
