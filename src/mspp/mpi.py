"""Sort-last rendering on MPI (ALGORITHMS.md §10, second half): one frame of one volume drawn by
several processes, each holding a convex part of it.

Every rank plans the same global frame (slice stack, groups, matrices) for a bricked volume
(§9). The brick grid is cut into ``R`` slabs of whole bricks along its longest axis; rank ``r``
owns slab ``r`` (:class:`Share`): its bricks, and its neighbours' within a sample's reach, are
resident (so a sample near the slab's face reads what it would read in one process), and a
sample is drawn on the rank whose slab holds its plane point (``clip.glsl``, ``owned``; the
slabs are half-open, so each point is one rank's). A pre-integrated slab is not cut at a face:
it reads on into the neighbour's resident bricks, as in one process.

Per group the executor calls :class:`FrameSync` between passes (:meth:`Executor.execute`'s
``hook``): after the group's light pass, the light layers are read back, multiplied across the
ranks with one ``MPI.Allreduce`` (``MPI.PROD`` of float32 buffers) and written back, so the
eye pass and the attenuation update read the global layers and shadows cross ranks exactly:

- MSPP (``light-mrt``): the layers hold each slice's light-step opacity ``L_j``; the product
  of ``1 - L_j`` over the ranks is the slice's transmittance (the sum of §10 where each texel
  is non-zero on one rank; the product also composes a slab cut between two ranks);
- half-angle (``light``): the buffer holds ``T_prev * (1 - alpha)``; each rank sends its
  factor ``T / T_prev``, and ``T_prev`` times the product is the global buffer;
- fused MSPP (``fused-light``): the layers hold ``A * prod_{j<i} (1 - alpha_j)`` and ``A``
  the group's result; each rank sends them divided by the group's ``A`` from before;
- a light volume's build (``light-volume``, before the frames that read it): as fused MSPP's,
  its layers those of the group's planes in the 3-D texture, so every rank ends with the whole
  light volume and the eye passes read it as in one process (all ranks build together, when
  any rank's texture does not hold the light volume's key).

Before the resolve, each rank's eye buffer (premultiplied RGBA, float32) is gathered on rank 0
(``MPI.Gather``, direct-send) and composited front to back in the slabs' visibility order from
the eye; rank 0 resolves and writes the image. MPI does all the transport.

:class:`SortLastRenderer` is the API; ``mpiexec -n R mspp render IN -o OUT.png --mpi`` the
command (docs/parallel.md). Without an MPI launcher, ``--mpi`` is one error line.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .arrays import as_volume
from .bricks import GHOST, BrickLayout
from .errors import InputError, MsppError
from .gpu import egl
from .renderer import Renderer
from .scene import Camera, RenderSettings
from .settings import AUTO

__all__ = [
    "LAUNCHER_VARIABLES",
    "METHODS",
    "FrameSync",
    "MPIStats",
    "Share",
    "SortLastRenderer",
    "composite_front_to_back",
    "launched",
    "sync_points",
    "visibility_order",
    "world",
]

LAUNCHER_VARIABLES = (
    "PMI_SIZE",  # MPICH's Hydra, Intel MPI, SLURM's PMI-2
    "PMI_RANK",
    "PMIX_RANK",  # PMIx launchers (Open MPI 5's prterun, srun --mpi=pmix)
    "OMPI_COMM_WORLD_SIZE",  # Open MPI
    "MV2_COMM_WORLD_SIZE",  # MVAPICH
)
"""Environment variables an MPI launcher sets in the processes it starts."""

METHODS = ("half-angle", "mspp", "mspp-fused")
"""The methods sort-last rendering runs (the shadowed ones; without shadows, just as well)."""

_LAUNCH = "mpiexec -n N mspp render INPUT -o OUT.png --mpi"


def launched() -> bool:
    """Whether this process was started by an MPI launcher (``mpiexec``, ``mpirun``, ``srun``)."""
    return any(os.environ.get(v) for v in LAUNCHER_VARIABLES)


def world():
    """``MPI.COMM_WORLD``; :class:`MsppError` when mpi4py is missing or no launcher started
    this process (``--mpi`` in a plain process would render alone while the user expects a
    parallel run)."""
    if not launched():
        raise MsppError(f"--mpi needs an MPI launcher: run {_LAUNCH}")
    try:
        from mpi4py import MPI
    except ImportError:
        raise MsppError('--mpi needs mpi4py: pip install "mspp[mpi]"') from None
    return MPI.COMM_WORLD


# -- the rank's share of the volume ------------------------------------------------------------


@dataclass(frozen=True)
class Share:
    """Rank ``rank`` of ``ranks``' slab of the brick grid (NumPy only).

    The grid is cut along its longest axis (the first of equal ones) into ``ranks`` runs of
    whole bricks as equal as they can be (``numpy.array_split``)."""

    rank: int
    ranks: int

    @staticmethod
    def axis(layout: BrickLayout) -> int:
        return int(np.argmax(layout.grid))

    def check(self, layout: BrickLayout) -> None:
        """:class:`InputError` when a rank would own no brick."""
        k = self.axis(layout)
        n = layout.grid[k]
        if n < self.ranks:
            raise InputError(
                f"{self.ranks} MPI ranks, but the volume has {n} bricks along its longest"
                f" axis ({' x '.join(map(str, layout.grid))} bricks of"
                f" {' x '.join(map(str, layout.brick))} voxels): a rank would own none; run"
                f" at most {n} ranks or give a smaller --brick-size"
            )

    def bricks(self, layout: BrickLayout, rank: int | None = None) -> tuple[int, int]:
        """The run ``[b0, b1)`` of brick indices along :meth:`axis` that ``rank`` owns."""
        self.check(layout)
        k = self.axis(layout)
        part = np.array_split(np.arange(layout.grid[k]), self.ranks)[
            self.rank if rank is None else rank
        ]
        return int(part[0]), int(part[-1]) + 1

    def interval(self, layout: BrickLayout, rank: int | None = None) -> tuple[float, float]:
        """The slab of ``rank`` along :meth:`axis`, in texture coordinates (0..1)."""
        b0, b1 = self.bricks(layout, rank)
        k = self.axis(layout)
        b, d = layout.brick[k], layout.dims[k]
        return b0 * b / d, min(b1 * b, d) / d

    def resident(self, layout: BrickLayout, needed: np.ndarray, reach: float) -> np.ndarray:
        """Of the bricks ``needed``, those of this rank's slab and those within ``reach``
        voxels of it (what a sample of the slab reads: its pre-integrated slab, a gradient's
        neighbours, a filter's half voxel; the polygon pieces of slabs that reach in)."""
        b0, b1 = self.bricks(layout)
        k = self.axis(layout)
        grow = math.ceil(reach / layout.brick[k])
        needed = np.asarray(needed)
        idx = np.array([layout.index(int(i))[k] for i in needed], dtype=np.int64)
        keep = (idx >= b0 - grow) & (idx < b1 + grow)
        return needed[keep] if len(needed) else needed

    def frame_values(self, layout: BrickLayout) -> dict:
        """The frame block's ``u_own`` and ``u_own_axis`` (clip.glsl, ``owned``): the samples
        whose plane point lies in this rank's slab, half-open ``[lo, hi)`` so that a point on
        the face between two slabs is the upper one's; the first and last slabs reach to
        infinity (a pre-integrated slab whose plane lies outside the box is a sample too)."""
        a, b = self.interval(layout)
        lo = -1e30 if self.rank == 0 else a
        hi = 1e30 if self.rank == self.ranks - 1 else b
        return {"u_own": (lo, hi), "u_own_axis": self.axis(layout)}


def brick_size_for(dims: Sequence[int], ranks: int, max_3d: int) -> int:
    """The brick size ``--mpi`` takes for ``brick_size="auto"``: the longest axis in ``ranks``
    bricks (within the 3-D texture limit)."""
    return max(1, min(-(-max(int(d) for d in dims) // ranks), max_3d - 2 * GHOST))


def visibility_order(intervals, axis: int, camera: Camera, extents) -> list[int]:
    """The ranks front to back as the eye sees their slabs (``intervals``: each rank's
    ``(lo, hi)`` along ``axis``, texture coordinates). Every eye ray crosses slabs of one
    axis monotonically, so sorting by the distance from the eye (orthographic: along the view
    direction) is a visibility order for every pixel at once."""
    ext = np.asarray(extents, dtype=np.float64)
    lo = np.array([(a - 0.5) * ext[axis] for a, _ in intervals])
    hi = np.array([(b - 0.5) * ext[axis] for _, b in intervals])
    if camera.projection == "orthographic":
        v = float(camera.view_direction()[axis])
        key = lo if v >= 0 else -hi
    else:
        e = float(camera.eye(ext)[axis])
        key = np.maximum(np.maximum(lo - e, e - hi), 0.0) + 1e-9 * np.abs(0.5 * (lo + hi) - e)
    return [int(i) for i in np.argsort(key, kind="stable")]


def composite_front_to_back(partials: np.ndarray, order: Sequence[int]) -> np.ndarray:
    """Premultiplied RGBA partial images ``(R, H, W, 4)`` composited front to back in
    ``order``: ``C += (1 - A) c``, ``A += (1 - A) a``."""
    out = np.array(partials[order[0]], dtype=np.float32)
    for r in order[1:]:
        p = partials[r]
        out += (1.0 - out[..., 3:4]) * p
    return out


# -- between passes ----------------------------------------------------------------------------


def sync_points(plan) -> dict[int, list[tuple]]:
    """Where :class:`FrameSync` acts in ``plan``: before row ``i``, what to do, in order.

    ``("alpha", roles)`` after an MSPP light pass (its layers, one per slice of the group),
    ``("ratio", role)`` after a half-angle light pass, ``("fused", layers, first, count, A)``
    after a fused MSPP light pass (its layers ``0..count-1``) and after a pass of a light
    volume's build (the layers of its planes, ``first..first+count-1`` of the volume),
    ``("composite", "eye")`` before the resolve. A light pass split by brick streaming is
    synchronised after its last part."""
    rows = plan.rows.tolist()
    kinds = [plan.passes[r[0]].kind for r in rows]
    out: dict[int, list[tuple]] = {}
    for i, (t, start, stop, _, _) in enumerate(rows):
        p = plan.passes[t]
        last = i + 1 == len(rows) or kinds[i + 1] != p.kind
        if p.kind == "light-mrt" and last:
            action = ("alpha", plan.framebuffers[p.target].color[: stop - start])
        elif p.kind == "light" and last:
            action = ("ratio", plan.framebuffers[p.target].color[0])
        elif p.kind in ("fused-light", "light-volume"):
            layers = next(r for _, r, a in p.images if a == "w")
            a_role = next(r for _, r, a in p.images if a == "rw")
            first = start if p.kind == "light-volume" else 0
            action = ("fused", layers, first, stop - start, a_role)
        elif p.kind == "resolve":  # after a last light pass's reduction in the same place
            out.setdefault(i, []).append(("composite", "eye"))
            continue
        else:
            continue
        out.setdefault(i + 1, []).append(action)
    return out


@dataclass
class MPIStats:
    """One sort-last frame's traffic and time on this rank.

    ``allreduce_bytes`` is what this rank contributed to its ``allreduces`` (each rank
    contributes as much; an MPI ring allreduce moves about twice that per rank), and
    ``composite_bytes`` its eye partial sent to rank 0 (which receives ``R - 1`` of them).
    Times are wall clock on this rank, in ms: ``wait_ms`` waiting at each reduction for this
    rank's passes since the last one to finish (``glFinish``: rendering that a deferred
    renderer does then, not overhead), ``allreduce_ms`` inside ``MPI.Allreduce`` (the wait
    for the slowest rank included), ``readback_ms`` reading and writing the layers and the
    arithmetic around the reduction, ``composite_ms`` the gather, the composite and its
    upload."""

    ranks: int
    allreduces: int = 0
    allreduce_bytes: int = 0
    allreduce_ms: float = 0.0
    wait_ms: float = 0.0
    readback_ms: float = 0.0
    composite_bytes: int = 0
    composite_ms: float = 0.0
    bricks: tuple[int, int] = (0, 0)  # the rank's run of bricks along the cut axis
    resident: int = 0  # bricks resident on this rank

    def as_rows(self) -> list[tuple[str, str]]:
        mib = 2**20
        return [
            ("MPI ranks", str(self.ranks)),
            ("allreduces per frame", str(self.allreduces)),
            ("allreduce traffic per rank", f"{self.allreduce_bytes / mib:.2f} MiB"),
            ("time in allreduce", f"{self.allreduce_ms:.1f} ms"),
            ("waiting for the passes", f"{self.wait_ms:.1f} ms"),
            ("layer read-back and write", f"{self.readback_ms:.1f} ms"),
            ("composite traffic per rank", f"{self.composite_bytes / mib:.2f} MiB"),
            ("time in compositing", f"{self.composite_ms:.1f} ms"),
            ("bricks resident on rank 0", str(self.resident)),
        ]


def _read(tex, shape) -> np.ndarray:
    dtype = np.float16 if tex.dtype == "f2" else np.float32
    return np.frombuffer(tex.read(), dtype=dtype).reshape(shape).astype(np.float32)


def _write(tex, array: np.ndarray, viewport=None) -> None:
    dtype = np.float16 if tex.dtype == "f2" else np.float32
    tex.write(np.ascontiguousarray(array, dtype=dtype).tobytes(), viewport=viewport)


@dataclass
class FrameSync:
    """The executor's hook for one sort-last frame (:func:`sync_points`): reduces the light
    layers across ``comm`` and composites the eye partials on rank 0 in ``order``."""

    comm: object
    plan: object
    order: list[int]
    stats: MPIStats
    rows: dict = field(init=False)
    _prev: dict = field(init=False, default_factory=dict)
    _reduce_ms: float = field(init=False, default=0.0)
    _reader: object = field(init=False, default=None)  # egl.layer_reader's, False: none

    def __post_init__(self):
        self.rows = sync_points(self.plan)

    def for_build(self, build) -> FrameSync:
        """The hook for the plan that builds one of the frame's derived textures (the light
        volume, whose build passes are reduced as fused MSPP's light passes are)."""
        return FrameSync(self.comm, build, self.order, self.stats)

    def _layers(self, tex, first: int, count: int) -> np.ndarray:
        """Layers ``first..first+count-1`` of ``tex`` as float32 (only those where the
        context is EGL's, :func:`mspp.gpu.egl.layer_reader`)."""
        if self._reader is None:
            self._reader = egl.layer_reader() or False
        if self._reader:
            return self._reader(tex, first, count)
        w, h = tex.size[:2]
        return _read(tex, (tex.size[2], h, w))[first : first + count]

    def _allreduce(self, buf: np.ndarray) -> None:
        from mpi4py import MPI

        t0 = time.perf_counter()
        self.comm.Allreduce(MPI.IN_PLACE, buf, op=MPI.PROD)
        self._reduce_ms = _since(t0)
        self.stats.allreduce_ms += self._reduce_ms
        self.stats.allreduces += 1
        self.stats.allreduce_bytes += buf.nbytes

    def _before(self, role: str, shape) -> np.ndarray:
        # transmittance buffers start at 1 (AttenuationPair's clear) and then hold what the
        # last reduction wrote
        prev = self._prev.get(role)
        if prev is None:
            prev = self._prev[role] = np.ones(shape, dtype=np.float32)
        return prev

    def __call__(self, i: int, executor) -> None:
        t0 = time.perf_counter()
        executor.ctx.finish()
        self.stats.wait_ms += _since(t0)
        for action in self.rows[i]:
            self._act(action, executor.textures)

    def _act(self, action: tuple, tex) -> None:
        t0 = time.perf_counter()
        f = self.plan.frame
        if action[0] == "composite":
            self._composite(tex[action[1]], f.size)
            return
        ls = (f.light_size, f.light_size)
        if action[0] == "alpha":
            layers = [tex[r] for r in action[1]]
            buf = 1.0 - np.stack([_read(t, ls) for t in layers])
            self._allreduce(buf)
            for t, b in zip(layers, buf, strict=True):
                _write(t, 1.0 - b)
        elif action[0] == "ratio":
            t = tex[action[1]]
            prev = self._before(action[1], ls)
            buf = _ratio(_read(t, ls), prev)
            self._allreduce(buf)
            prev *= buf
            _write(t, prev)
        else:  # fused: the group's layers and A, relative to A before the group
            _, layers_role, k, m, a_role = action
            layers, a_tex = tex[layers_role], tex[a_role]
            prev = self._before(a_role, ls)
            group = self._layers(layers, k, m)
            buf = _ratio(np.concatenate([group, _read(a_tex, ls)[None]]), prev)
            self._allreduce(buf)
            buf *= prev
            _write(layers, buf[:m], viewport=(0, 0, k, *ls, m))  # the group's layers only
            prev[...] = buf[m]
            _write(a_tex, prev)
        self.stats.readback_ms += _since(t0) - self._reduce_ms

    def _composite(self, eye, size) -> None:
        t0 = time.perf_counter()
        w, h = size
        partial = np.ascontiguousarray(_read(eye, (h, w, 4)))
        gathered = np.empty((self.comm.size, h, w, 4), np.float32) if self.comm.rank == 0 else None
        self.comm.Gather(partial, gathered, root=0)
        self.stats.composite_bytes += partial.nbytes
        if self.comm.rank == 0:
            _write(eye, composite_front_to_back(gathered, self.order))
        self.stats.composite_ms += _since(t0)


def _since(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _ratio(t: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """``t / prev`` where ``prev`` lets light through, 1 where it does not (there the buffer
    stays 0 whatever the factors)."""
    out = np.ones(np.broadcast_shapes(t.shape, prev.shape), dtype=np.float32)
    np.divide(t, prev, out=out, where=np.broadcast_to(prev > 0, out.shape))
    return out


# -- the API -----------------------------------------------------------------------------------


class SortLastRenderer:
    """A :class:`~mspp.renderer.Renderer` on each rank of ``comm`` that together draw one frame
    (sort-last, see the module docstring).

    Parameters
    ----------
    comm : mpi4py.MPI.Comm, optional
        The ranks that render (default: :func:`world`, which refuses a process no MPI
        launcher started).
    size, settings, ctx
        As :class:`~mspp.renderer.Renderer`'s (the same size and settings on every rank;
        ``ctx``: a context of the caller's, else the renderer makes its own).

    Examples
    --------
    Run under ``mpiexec -n 4 python script.py``:

    >>> with SortLastRenderer(size=(512, 512)) as r:         # doctest: +SKIP
    ...     image = r.render(mspp.load("engine.nrrd"), tf="engine", method="mspp")
    ...     if image is not None:                            # rank 0
    ...         mspp.output.save_image(image, "engine.png"); print(r.mpi_stats.as_rows())
    """

    def __init__(
        self,
        comm=None,
        *,
        size: Sequence[int] = (512, 512),
        settings: RenderSettings | None = None,
        ctx=None,
    ):
        self.comm = world() if comm is None else comm
        self.renderer = Renderer(size=size, settings=settings, ctx=ctx)
        self.mpi_stats: MPIStats | None = None

    @property
    def rank(self) -> int:
        return int(self.comm.rank)

    @property
    def ranks(self) -> int:
        return int(self.comm.size)

    @property
    def stats(self):
        """This rank's :class:`~mspp.renderer.FrameStats` of the last frame."""
        return self.renderer.stats

    def __enter__(self) -> SortLastRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        self.renderer.release()

    def _plan(self, volume, share: Share, kwargs: dict):
        """This rank's plan, once every rank has planned the same frame: a mistake on any
        rank is raised on all (none is left waiting in a collective), and ranks whose plans
        differ (a budget that made one rank's volume downsampled) are an error."""
        r = self.renderer
        r.share = share
        plan, error = None, None
        try:
            plan = r.plan(volume, **kwargs)
        except InputError as exc:
            error = str(exc)
        finally:
            r.share = None
        if plan is not None:
            f = plan.frame
            layout = plan.bricks.layout
            key = (layout.dims, layout.brick, f.stack.count, f.n, len(f.groups), f.light_size)
        else:
            key = None
        states = self.comm.allgather((error, key))
        errors = [e for e, _ in states if e is not None]
        if errors:
            raise InputError(errors[0])
        if len({k for _, k in states}) > 1:
            raise InputError(
                "the MPI ranks planned different frames (a rank's bricks exceed the memory"
                " budget, so its volume was downsampled); raise the budget (--max-memory) or"
                " run more ranks"
            )
        return plan

    def render(self, volume, **kwargs) -> np.ndarray | None:
        """Render one frame on every rank (call it on all of them, with the same arguments).

        Keywords as :meth:`Renderer.render` (``brick_size="auto"``: the longest axis in as
        many bricks as there are ranks); no meshes, ground or translucency. A light volume
        (``light_volume=True``) is built by every rank for the samples of its slab and
        completed across the ranks after each pass of its build, as fused MSPP's light
        passes are; every rank then holds the whole light volume, and later frames with the
        same light reuse it.

        Returns
        -------
        numpy.ndarray or None
            On rank 0 the ``(H, W, 4)`` uint8 image, within 2/255 of the single-process one;
            None on the others. :attr:`mpi_stats` holds the frame's traffic and times.

        Raises
        ------
        InputError
            A method other than :data:`METHODS`, meshes, a ground, translucency, or more
            ranks than bricks along the volume's longest axis (the same on every rank).
        """
        r = self.renderer
        volume = (
            volume if hasattr(volume, "dims") else as_volume(volume, kwargs.pop("spacing", None))
        )
        s = r.resolve_settings(
            **{k: kwargs[k] for k in ("method", "brick_size") if kwargs.get(k) is not None}
        )
        if s.method not in METHODS:
            raise InputError(f"--mpi renders the methods {', '.join(METHODS)}, not {s.method}")
        if kwargs.get("meshes") or kwargs.get("ground"):
            raise InputError("--mpi does not draw meshes or a ground yet; leave them out")
        brick = s.brick_size
        if brick == AUTO:
            brick = brick_size_for(volume.dims, self.ranks, r.max_texture_size)
        share = Share(self.rank, self.ranks)
        plan = self._plan(volume, share, {**kwargs, "brick_size": brick})
        if plan.frame.blur or any(build.frame.blur for _, build in plan.derived.values()):
            raise InputError("--mpi does not support translucency yet; use --translucency 0")
        _global_rects(self.comm, plan)
        layout = plan.bricks.layout
        intervals = [share.interval(layout, k) for k in range(self.ranks)]
        camera = kwargs.get("camera") or Camera()
        order = visibility_order(intervals, share.axis(layout), camera, plan.frame.extent)
        stats = MPIStats(self.ranks, bricks=share.bricks(layout), resident=len(plan.bricks.needed))
        # one rank has nothing to reduce or composite: its frame is the bricked one
        r.frame_hook = FrameSync(self.comm, plan, order, stats) if self.ranks > 1 else None
        if self.ranks > 1 and plan.derived:
            # a light volume's build reduces across the ranks: all build it or none does
            # (whatever one rank's texture pool kept)
            stale = r.executor.stale(plan)
            if max(self.comm.allgather(len(stale))) > 0:
                for role in plan.derived:
                    r.executor.invalidate(role)
        try:
            image = r.execute(plan)
        finally:
            r.frame_hook = None
        self.mpi_stats = stats
        return image if self.rank == 0 else None


def _global_rects(comm, plan) -> None:
    """MSPP's attenuation pass draws, per group, the light-buffer rectangle its slices cover
    (``methods.common.light_regions``), worked out from this rank's pieces; after the
    allreduce the layers hold every rank's: each rank draws the union of the ranks'
    rectangles (one small ``MPI.Allreduce`` of the corners, at planning)."""
    if "rects" not in plan.vertices:
        return
    from mpi4py import MPI

    from .methods.common import light_regions, rect_records

    rects = light_regions(plan.frame)
    live = (rects[:, 2] > 0) & (rects[:, 3] > 0)
    big = np.iinfo(np.int64).max
    lo = np.where(live[:, None], rects[:, :2], big).astype(np.int64)
    hi = np.where(live[:, None], rects[:, :2] + rects[:, 2:], -big).astype(np.int64)
    comm.Allreduce(MPI.IN_PLACE, lo, op=MPI.MIN)
    comm.Allreduce(MPI.IN_PLACE, hi, op=MPI.MAX)
    union = np.zeros_like(rects)
    any_live = hi[:, 0] > lo[:, 0]
    union[any_live] = np.concatenate([lo, hi - lo], axis=1)[any_live]
    records, first, count = rect_records(union, plan.frame.light_size)
    old = plan.vertices["rects"]
    plan.vertices["rects"] = replace(old, records=records, key=None)
    kinds = np.array([p.geometry == "rects" for p in plan.passes])
    at = np.flatnonzero(kinds[plan.rows["template"]])  # one attenuation pass per group
    if len(at) != len(first):
        raise ValueError(f"{len(at)} attenuation passes for {len(first)} groups")
    plan.rows["first"][at] = first
    plan.rows["count"][at] = count
