"""The renderer: plans frames, replays the plans on its GL context, collects statistics.

``Renderer.render(volume, ...)`` is ``Renderer.execute(Renderer.plan(volume, ...))``:

- :meth:`Renderer.plan` resolves the arguments and the settings, fits the volume to the GPU
  (announced downsampling), describes it (texture format, value mapping, empty-space blocks,
  cached per data array) and calls :func:`mspp.planner.plan_frame`, which is pure NumPy and
  returns a picklable :class:`~mspp.plan.FramePlan`;
- :meth:`Renderer.execute` replays a plan with :class:`~mspp.gpu.executor.Executor`, which
  keeps the GPU resources the plans declare (created on first use, re-created when their size
  or format changes, released when a frame no longer uses them) and reads the image back.

``Renderer`` is a context manager; :meth:`Renderer.release` (or leaving the ``with`` block)
frees its GL objects. :func:`render` is the one-shot form.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from .errors import GLError, InputError
from .frame import FRAME, IMAGES, SAMPLERS, SHADERS
from .recent import Recent
from .gpu import egl
from .gpu.context import capabilities, create_context, describe, egl_binding
from .gpu.executor import Executor, PassTimer
from .gpu.occupancy import BlockReducer, gpu_exact
from .gpu.specs import TextureSpec
from .gpu.staging import TextureStager
from .gpu.upload import VolumeUpload, plan_upload
from .mesh import Ground, Mesh, scene_surfaces
from .bricks import BrickLayout, BudgetError, choose_layout
from .emptyspace import block_min_max
from .lazy import LazyBricks, is_lazy
from .methods import get_method
from .plan import FramePlan
from .planner import plan_frame, volume_info, warm_occupancy
from .settings import AUTO
from .resample import fit
from .windows import choose_window
from .arrays import as_volume
from .scene import (
    Camera,
    Illumination,
    Light,
    RenderSettings,
    TransferFunction,
    Volume,
)

__all__ = ["FrameStats", "Renderer", "render"]


@dataclass(frozen=True)
class FrameStats:
    """Statistics of one frame.

    Attributes
    ----------
    passes : int
        Rendering passes: one target bound with one blend state and drawn into (the final
        resolve included).
    target_switches : int
        Times the bound framebuffer changed.
    draw_calls : int
        Draw calls issued.
    gpu_ms : float
        GPU time of the frame from a timer query (NaN where the driver gave none: llvmpipe's
        first timed frame of a context).
    wall_ms : float
        CPU wall time of the frame: planning (for :meth:`Renderer.render`), execution and
        read-back.
    breakdown : dict of str to float, optional
        ms by pass kind (eye, light, light-mrt, attenuation, blur, fused-light, fused-eye,
        caster, geometry, surface, resolve) when the renderer's ``profile`` is on, each pass
        bracketed by ``glFinish`` and timed on the CPU clock; then ``gpu_ms`` is their sum.
    buffer_bytes : int
        GPU memory of the render targets the frame used, as resident (eye buffer, 8-bit
        output, light buffers, raster targets, surface and caster buffers); with
        :attr:`Renderer.keep_frames` at 1 nothing else is. The volume, transfer-function and
        occupancy textures are not counted.
    plan_ms : float
        CPU time of planning the frame (NumPy; NaN for a plan made elsewhere).
    submit_ms : float
        CPU time of issuing the frame's GL commands (uploads included, read-back not).
    volume_bytes : int
        GPU memory of the volume as resident after the frame: its texture, or a bricked
        volume's atlas and brick table (what ``max_volume_mib`` bounds).
    light_volume_bytes : int
        GPU memory of the light volume the frame read (:mod:`mspp.lightvolume`; also in
        ``buffer_bytes``), 0 without.
    light_volume_built : bool
        Whether the frame (re)built the light volume before its eye passes.
    light_volume_ms : float
        The time of that build (ended by ``glFinish``; NaN when none ran).
    light_volume_shape : tuple of int
        The light volume's texels across, across and layers (``()`` without).
    """

    method: str
    slices: int
    slices_per_pass: int
    shadows: bool
    size: tuple[int, int]
    light_size: int
    passes: int
    target_switches: int
    draw_calls: int
    gpu_ms: float
    wall_ms: float
    buffer_bytes: int
    breakdown: dict[str, float] | None = None
    plan_ms: float = float("nan")
    submit_ms: float = float("nan")
    volume_bytes: int = 0
    light_volume_bytes: int = 0
    light_volume_built: bool = False
    light_volume_ms: float = float("nan")
    light_volume_shape: tuple[int, ...] = ()

    def as_rows(self) -> list[tuple[str, str]]:
        """``(label, value)`` pairs for printing."""
        return [
            ("method", self.method),
            ("slices", str(self.slices)),
            ("slices per pass", str(self.slices_per_pass)),
            ("shadows", "on" if self.shadows else "off"),
            ("image", f"{self.size[0]}x{self.size[1]}"),
            ("light buffer", f"{self.light_size}x{self.light_size}"),
            ("passes", str(self.passes)),
            ("render-target switches", str(self.target_switches)),
            ("draw calls", str(self.draw_calls)),
            ("GPU time", f"{self.gpu_ms:.2f} ms"),
            ("wall time", f"{self.wall_ms:.2f} ms"),
            ("planning", f"{self.plan_ms:.2f} ms"),
            ("buffer memory", f"{self.buffer_bytes / 2**20:.1f} MiB"),
            ("volume memory", f"{self.volume_bytes / 2**20:.1f} MiB"),
            *self._light_volume_rows(),
        ]

    def _light_volume_rows(self) -> list[tuple[str, str]]:
        if not self.light_volume_bytes:
            return []
        built = f"built, {self.light_volume_ms:.2f} ms" if self.light_volume_built else "reused"
        shape = " x ".join(map(str, self.light_volume_shape))
        mib = self.light_volume_bytes / 2**20
        return [("light volume", f"{shape}, {mib:.1f} MiB, {built}")]


def check_size(size: Sequence[int]) -> tuple[int, int]:
    """An image size ``(W, H)`` as two integers in 1..16384, else :class:`InputError`."""
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise InputError(f"size must be two integers (W, H), got {size!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise InputError(f"image size must be 1..16384 on each side, got {w}x{h}")
    return w, h


_TOKENS = itertools.count(1)


class _VolumeSlot:
    """The volume a renderer last planned with: its data, a token naming that data on the GPU
    (unique in the process), and what was computed from it (texture format, blocks)."""

    def __init__(self) -> None:
        self.data: np.ndarray | None = None
        self.volume: Volume | None = None
        self.key: tuple | None = None
        self._upload: VolumeUpload | None = None
        self._array: np.ndarray | None = None
        self.blocks: tuple[np.ndarray, np.ndarray] | None = None
        self.cache: dict = {}  # planning's, for this data (VolumeInfo.cache)

    def hold(self, volume: Volume) -> None:
        if volume.data is not self.data:
            self.data = volume.data
            self.key = ("volume", next(_TOKENS))
            self._upload = None
            self._array = None
            self.blocks = None
            self.cache = {}
        self.volume = volume

    def upload(self) -> VolumeUpload:
        if self._upload is None:
            self._upload = plan_upload(self.volume)
        return self._upload

    def layout(self, brick_size, max_3d: int, budget: int | None) -> BrickLayout | None:
        """How the volume is bricked for ``brick_size`` (cached per data, size and budget)."""
        key = ("layout", brick_size, max_3d, budget)
        if key not in self.cache:
            up = self.upload()
            per = TextureSpec("volume", (1, 1, 1), up.components, up.dtype).nbytes
            self.cache[key] = choose_layout(
                self.volume.dims, per, max_3d, budget, brick_size, lazy=is_lazy(self.volume.data)
            )
        return self.cache[key]

    def array(self) -> np.ndarray:
        """The texture's content, kept while the volume is held: a bricked volume's bricks
        are cut from it whenever the atlas needs one."""
        if self._array is None:
            up = self.upload()
            if is_lazy(self.volume.data):  # read and converted brick by brick
                self._array = LazyBricks(self.volume.data, up.convert, up.components)
            elif up.array is not None:
                self._array = up.array
            else:
                self._array = plan_upload(self.volume).array
        return self._array

    def voxels(self) -> np.ndarray:
        """The texture's content, once: afterwards only the format is kept (the converted
        array is built again should a texture need it again)."""
        up = self.upload()
        if up.array is None:
            up = plan_upload(self.volume)
        self._upload = replace(up, array=None)
        return up.array


def gpu_time_ms(ns: int, wall_s: float) -> float:
    """A frame's timer query result ``ns`` in milliseconds, or NaN where it is not a time:
    longer than ``wall_s``, the wall time from before the query began to after its result
    was read (a read that waits for it, so the GPU cannot have taken longer), or 2**32 - 1,
    where a 32-bit read saturates. llvmpipe answers a context's first timed frame with such
    values (2**32 - 1 read in 32 bits, some 10**13 ns read in 64)."""
    if ns < 0 or ns == 2**32 - 1 or ns > wall_s * 1e9:
        return float("nan")
    return ns / 1e6


def _one_of(name: str, value: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else an :class:`InputError` naming them."""
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}"
        raise InputError(f"{name} must be {listed}, got {value!r}")
    return value


class Renderer:
    """Offscreen volume renderer that keeps its GPU resources between frames.

    Parameters
    ----------
    size : tuple of int
        Image size ``(W, H)``.
    ctx : moderngl.Context, optional
        An existing context to render with (not released by this object). By default a
        standalone EGL context is created and owned.
    settings : RenderSettings, optional
        Default settings for :meth:`render`; keywords given there override them.

    Examples
    --------
    >>> with mspp.Renderer(size=(512, 512)) as r:          # doctest: +SKIP
    ...     img = r.render(volume, method="mspp", slices_per_pass=4)
    ...     plan = r.plan(volume, method="mspp-fused")     # NumPy only: inspect, pickle
    ...     img = r.execute(plan)
    """

    def __init__(
        self,
        size: Sequence[int] = (512, 512),
        *,
        ctx: moderngl.Context | None = None,
        settings: RenderSettings | None = None,
    ):
        self.size = check_size(size)
        self.settings = settings or RenderSettings()
        self._owns_ctx = ctx is None
        # the context current before this renderer made its own: current again on release
        self._before = egl.current() if ctx is None else None
        self.ctx = create_context() if ctx is None else ctx
        self._mine = egl_binding(self.ctx)  # what makes it current (None: a window's context)
        self._make_current()  # the objects made below are its context's
        self.caps = capabilities(self.ctx)
        self.executor = Executor(self.ctx, SHADERS, SAMPLERS, IMAGES, FRAME)
        # llvmpipe rasterises in the thread that flushes or meets a memory barrier: flushed at
        # each target change and barriers met without Python's lock, so a series' reader
        # thread runs beside it; a hardware driver's GL calls return at once, and a flush a
        # pass would only add to the CPU's cost per pass there. Whether the driver runs on the
        # CPU (llvmpipe, softpipe) is decided once, read per frame.
        self._on_cpu = any(
            n in self.caps.renderer.lower() for n in ("llvmpipe", "softpipe", "swrast")
        )
        self.executor.flush = egl.flusher() if self._on_cpu else None
        self.executor.barrier = egl.barrier() if self._on_cpu else None
        self.stats: FrameStats | None = None
        self.profile = False  # time each pass (FrameStats.breakdown) instead of the frame
        # sort-last rendering (mspp.mpi): this rank's share of the bricks, planned with, and
        # the hook the executor calls between passes (None: the whole volume, no hook)
        self.share = None
        self.frame_hook = None
        # the frame's GPU time, read in 64 bits where the context is EGL's
        self._query = egl.time_query() or self.ctx.query(time=True)
        self._fitted: tuple[np.ndarray, int, Volume] | None = None
        self._surfaces: tuple | None = None  # (key, meshes, SurfaceSet): reused while unchanged
        self._slot = _VolumeSlot()
        self._resolved = Recent(16)  # resolve_settings' recent results
        self._output: moderngl.Framebuffer | None = None
        self._last: FramePlan | None = None
        self._wrapped: tuple | None = None  # (array, spacing, Volume) of the last array drawn
        self._planned: tuple | None = None  # (windowed Volume, tf, camera) of the last plan
        self._fallback: str | None = None  # why the last bricked plan was downsampled instead
        self._reducer: BlockReducer | None = None
        self._stager: TextureStager | None = None  # None: not made yet; False: cannot be
        self._scene_settings: tuple | None = None  # (tf, settings) of the last plan
        self.occupancy = "auto"
        self.slice_cut = "auto"

    @property
    def slice_cut(self) -> str:
        """Where the slice polygons of half-angle, MSPP and view-aligned frames are cut:
        ``"gpu"``, in the vertex shader from the plane index (slice.vert; the plan holds no
        slice vertices and nothing is uploaded for them); ``"cpu"``, in NumPy
        (:mod:`mspp.geometry`); ``"auto"`` (the default), the GPU on a hardware driver and
        the CPU on a software one (llvmpipe), where the shader's vertices, 12 a slice each
        cutting the whole polygon in float64, cost the same CPU cores several times what
        planning them does. The same triangles bit for bit (tested), hence the same image.
        Bricked frames are always cut on the CPU, per brick. Fused MSPP cuts no slice
        polygons: its covers are made by a geometry shader once per group (slab.geom) with
        ``"gpu"`` and ``"auto"`` on every driver, planned in NumPy with ``"cpu"``."""
        return self._slice_cut

    @slice_cut.setter
    def slice_cut(self, value: str) -> None:
        self._slice_cut = _one_of("slice_cut", value, ("auto", "gpu", "cpu"))

    @property
    def occupancy(self) -> str:
        """Where a new volume's empty-space blocks (per-block min / max) are computed:
        ``"gpu"``, by a compute pass over the volume texture as uploaded
        (:mod:`mspp.gpu.occupancy`); ``"numpy"``, by :func:`mspp.emptyspace.block_min_max`;
        ``"auto"`` (the default), the GPU on a hardware driver and NumPy on a software one
        (llvmpipe, softpipe), where the compute pass would run on the same CPU cores, slower
        than NumPy's contiguous reduction. Either gives the same grid (tested), hence the
        same image. A bricked volume, and integers that float32 rounds, always take NumPy's."""
        return self._occupancy

    @occupancy.setter
    def occupancy(self, value: str) -> None:
        self._occupancy = _one_of("occupancy", value, ("auto", "gpu", "numpy"))

    @property
    def keep_frames(self) -> int:
        """How many recent frames' GPU resources stay resident (default 1: a frame releases
        what it does not declare, so a change of size, precision, n or method frees the old
        buffers). Something that alternates between k kinds of frame (a viewer's preview and
        still frames, a benchmark interleaving k cases) sets k, and no frame re-creates what
        another declared."""
        return self.executor.keep_plans

    @keep_frames.setter
    def keep_frames(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"keep_frames must be a positive integer, got {value!r}")
        self.executor.keep_plans = value

    @property
    def max_targets(self) -> int:
        """The GPU's colour attachments (bounds MSPP's slices per pass with shadows)."""
        return self.caps.max_color_attachments

    @property
    def framebuffer(self) -> moderngl.Framebuffer | None:
        """The 8-bit sRGB target the last frame was resolved into (GL orientation: row 0 at
        the bottom), owned by this renderer and reused by the next frame; None before the
        first frame. A window blits it with ``ctx.copy_framebuffer(ctx.screen, fb)``."""
        return self._output

    @property
    def gl_description(self) -> str:
        """``renderer / version`` of the GL context."""
        return describe(self.ctx)

    # -- context manager -------------------------------------------------------------------

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def _make_current(self) -> None:
        """Make this renderer's context the current one where another is (a renderer made
        since, a notebook's other widget): moderngl draws into the current context. Only for
        contexts :func:`~mspp.gpu.context.create_context` made; a window's is its toolkit's."""
        if self._mine is not None and egl.library().eglGetCurrentContext() != self._mine[3]:
            egl.make_current(self._mine)

    def release(self) -> None:
        """Free all GL resources (and the context, when this renderer created it)."""
        if self.ctx is None:
            return
        now = egl.current() if self._mine is not None else None
        self._make_current()  # its objects are deleted in its context, whichever is current
        if self._stager:
            self._stager.close()
        self._stager = None
        self.executor.release()
        if isinstance(self._query, egl.TimeQuery):
            self._query.release()
        if self._reducer is not None:
            self._reducer.release()
            self._reducer = None
        self._output = None
        if self._owns_ctx:
            self.ctx.release()
        if now is not None:  # current again: what was at this call, unless that was its own
            if self._owns_ctx and now[3] == self._mine[3]:
                now = self._before  # (else the destroyed context would stay current)
            egl.make_current(now)
        self.ctx = None

    def light_buffer(self) -> np.ndarray | None:
        """The last frame's final light transmittance (half-angle's ``T`` after the last slice,
        MSPP's attenuation ``A``) as float32 ``(R, R)`` in [0, 1], row 0 at the top as seen
        from the light; None when the last frame had no shadows."""
        self._make_current()
        plan = self._last
        if plan is None or plan.light_result is None:
            return None
        spec = plan.textures[plan.light_result]
        raw = self.executor.pool.get(plan.light_result, spec).read(alignment=1)
        r = spec.size[0]
        dtype = np.float32 if spec.dtype == "f4" else np.float16
        a = np.frombuffer(raw, dtype=dtype).reshape(r, r).astype(np.float32)
        return np.clip(a[::-1], 0.0, 1.0)

    def _scene_surfaces(self, meshes, ground, camera: Camera, extents: np.ndarray):
        """:func:`mspp.mesh.scene_surfaces` and a key for them, cached while the same
        (immutable) meshes, ground, up axis and box come back, so their triangles are built
        and uploaded once."""
        meshes = (meshes,) if isinstance(meshes, Mesh) else tuple(meshes)
        key = (tuple(map(id, meshes)), ground, camera.up, tuple(float(x) for x in extents))
        if self._surfaces is None or self._surfaces[0] != key:
            surfaces = scene_surfaces(meshes, ground, camera, extents)
            token = None if surfaces is None else ("surfaces", next(_TOKENS))
            self._surfaces = (key, meshes, surfaces, token)  # the meshes keep their ids valid
        return self._surfaces[2], self._surfaces[3]

    def _gpu_ms(self, since: float) -> float:
        """The frame's timer query in ms (its read waits for it); ``since`` is
        ``time.perf_counter()`` before the query began (:func:`gpu_time_ms`)."""
        ns = self._query.elapsed
        return gpu_time_ms(ns, time.perf_counter() - since)

    # -- volumes ---------------------------------------------------------------------------

    @property
    def max_texture_size(self) -> int:
        """The driver's largest 3-D texture side (``GL_MAX_3D_TEXTURE_SIZE``)."""
        return self.caps.max_3d_texture_size

    def fit_volume(self, volume: Volume, budget_mib: int | None = None) -> Volume:
        """``volume``, or its announced downsampling when it exceeds the memory budget
        (``RenderSettings.max_volume_mib``). Cached per data array."""
        budget = (budget_mib or self.settings.max_volume_mib) * 2**20
        c = self._fitted
        if c is None or c[0] is not volume.data or c[1] != budget:
            # beyond the 3-D texture size a volume is bricked (mspp.bricks), not downsampled
            fitted = fit(volume, None, budget, reason="the volume memory budget")
            self._fitted = c = (volume.data, budget, fitted)
        fitted = c[2]
        if fitted.data is volume.data:
            return volume
        return fitted.with_window(volume.effective_window)

    def resolve_settings(self, **overrides) -> RenderSettings:
        """This renderer's settings with the non-``None`` keywords replaced (validated; the
        last few combinations are remembered, as frames of an animation repeat them)."""
        given = {k: v for k, v in overrides.items() if v is not None}
        if "background" in given:
            given["background"] = tuple(given["background"])
        for name in ("crop", "clip_planes"):  # hashable for the cache; checked by the dataclass
            if name in given and not isinstance(given[name], str):
                given[name] = _nested_tuple(given[name])
        try:
            key = (self.settings, tuple(sorted(given.items())))
            hit = self._resolved.get(key)
        except TypeError:  # an unhashable value: validation will say what is wrong
            key = hit = None
        if hit is None:
            hit = replace(self.settings, **given)
            if key is not None:
                self._resolved.put(key, hit)
        return hit

    # -- frames ----------------------------------------------------------------------------

    def _volume(self, data, spacing) -> Volume:
        """``data`` as a Volume (:func:`mspp.arrays.as_volume`); the same array and spacing
        as the last call give the same Volume again, so its upload and auto window are
        reused from frame to frame."""
        if isinstance(data, Volume) and spacing is None:
            return data
        key = (spacing if spacing is None else tuple(float(x) for x in spacing),)
        last = self._wrapped
        if last is not None and last[0] is data and last[1] == key:
            return last[2]
        volume = as_volume(data, spacing)
        self._wrapped = (data, key, volume)
        return volume

    def plan(
        self,
        volume: Volume,
        *,
        tf: TransferFunction | str | None = None,
        window: Sequence[float] | str | None = None,
        spacing: Sequence[float] | None = None,
        camera: Camera | None = None,
        light: Light | None = None,
        illumination: Illumination | None = None,
        method: str | None = None,
        slices: int | str | None = None,
        quality: float | None = None,
        slices_per_pass: int | str | None = None,
        shadows: bool | None = None,
        light_volume: bool | None = None,
        light_volume_divisor: int | None = None,
        size: Sequence[int] | None = None,
        background: Sequence[float] | None = None,
        transparent: bool | None = None,
        light_size: int | str | None = None,
        precision: str | None = None,
        early_termination: float | None = None,
        skip_empty: bool | None = None,
        preintegrate: bool | None = None,
        max_volume_mib: int | None = None,
        brick_size: int | str | None = None,
        crop: Sequence[float] | None = None,
        clip_planes: Sequence[Sequence[float]] | None = None,
        meshes: Sequence[Mesh] = (),
        ground: Ground | bool | None = None,
    ) -> FramePlan:
        """Plan one frame (NumPy only; no GL call, except that with :attr:`occupancy` on the
        GPU a new volume is uploaded and its empty-space blocks reduced). Keywords as
        :meth:`render`.

        The plan can be inspected (:attr:`~mspp.plan.FramePlan.commands`), pickled, and
        replayed with :meth:`execute`, here (the volume is remembered) or on another renderer
        (``execute(plan, volume=...)``).
        """
        self._make_current()
        t0 = time.perf_counter()
        if self.ctx is None:
            raise InputError("this Renderer was released; create a new one")
        volume = self._volume(volume, spacing)
        if size is not None:
            self.size = check_size(size)
        s = self.resolve_settings(
            method=method,
            slices=slices,
            quality=quality,
            slices_per_pass=slices_per_pass,
            shadows=shadows,
            light_volume=light_volume,
            light_volume_divisor=light_volume_divisor,
            background=background,
            transparent=transparent,
            light_size=light_size,
            precision=precision,
            early_termination=early_termination,
            skip_empty=skip_empty,
            preintegrate=preintegrate,
            max_volume_mib=max_volume_mib,
            brick_size=brick_size,
            crop=crop,
            clip_planes=clip_planes,
        )
        tf = TransferFunction.preset(tf) if isinstance(tf, str) else tf
        tf = tf or TransferFunction.preset("grayscale")
        chosen = choose_window(volume, window, tf)
        if chosen != volume.window:
            volume = volume.with_window(chosen)
        camera = camera or Camera()
        if ground is True:
            ground = Ground()
        elif ground is False:
            ground = None
        if ground is not None and not isinstance(ground, Ground):
            raise InputError(f"ground must be a mspp.Ground or a bool, got {type(ground).__name__}")
        m = get_method(s.method)
        self._scene_settings = (tf, s)  # what a series' next step is planned ahead for
        scene = dict(tf=tf, camera=camera, light=light, illumination=illumination)
        self._planned = (volume, tf, camera)  # what overlays describe (render(overlays=...))
        self._fallback = None
        plan = None
        # over the budget, the volume is bricked and streamed through a pool within it; a
        # pass that reads more bricks than the pool holds (fused MSPP's group: its slab) takes
        # fewer slices per pass where the count is "auto", and else the volume is downsampled
        tries = [s]
        if s.slices_per_pass == AUTO and m.multi_slice:
            n = m.default_n(self.caps.max_color_attachments, s.shadows and m.casts_shadows) // 2
            while n >= 1:
                tries.append(replace(s, slices_per_pass=n))
                n //= 2
        for t in tries:
            try:
                plan = self._plan_volume(volume, t, m, meshes, ground, scene, stream=True)
                break
            except BudgetError as exc:  # one pass reads more bricks than the budget holds
                self._fallback = str(exc)
        if plan is None:
            plan = self._plan_volume(volume, s, m, meshes, ground, scene, stream=False)
        plan.meta["plan_ms"] = (time.perf_counter() - t0) * 1e3
        return plan

    def _plan_volume(self, volume, s, m, meshes, ground, scene, stream: bool) -> FramePlan:
        """:func:`plan_frame` for ``volume`` as is (``stream``: bricked when it exceeds the
        budget) or fitted to the budget by announced downsampling."""
        budget = s.max_volume_mib * 2**20
        fitted = volume if stream else self.fit_volume(volume, s.max_volume_mib)
        slot = self._slot
        slot.hold(fitted)
        staged = self._stager.staged_for(fitted.data) if self._stager else None
        if staged is not None and slot._upload is None:  # written by the series' reader
            slot._upload = staged.upload
            slot.cache.update(staged.cache)  # and what it planned ahead
        wants_blocks = s.skip_empty and m.uses_occupancy and slot.blocks is None
        if wants_blocks and fitted._blocks is not None:  # computed ahead (a series' reader)
            slot.blocks = fitted._blocks
        elif wants_blocks and fitted._range is None and fitted.data.dtype.kind in "ui":
            if not self._gpu_blocks():  # a new integer volume: its grid gives its range too
                slot.blocks = block_min_max(fitted.data)  # (integers: no texel scale)
                fitted._range = (float(slot.blocks[0].min()), float(slot.blocks[1].max()))
        upload = slot.upload()
        layout = slot.layout(s.brick_size, self.max_texture_size, budget)
        info = volume_info(
            fitted,
            upload,
            slot.blocks,
            key=slot.key,
            need_blocks=False,
            cache=slot.cache,
            layout=layout,
        )
        self._swap_staged(info, fitted is volume)
        blocks_used = m.uses_occupancy or layout is not None or s.light_volume
        if s.skip_empty and blocks_used and slot.blocks is None:
            slot.blocks = self._blocks(fitted, upload, info)
            info = replace(info, blocks=slot.blocks)
        surfaces, surfaces_key = self._scene_surfaces(
            meshes, ground, scene["camera"], fitted.extents
        )
        return plan_frame(
            info,
            s,
            self.size,
            self.caps,
            **scene,
            surfaces=surfaces,
            surfaces_key=surfaces_key,
            share=self.share,
            gpu_cut=self._gpu_cut(m),
        )

    def stager(self) -> TextureStager | None:
        """The writer of a time series' next step into a spare volume texture from the
        series' reader thread (:meth:`mspp.series.Series.playing`, :mod:`mspp.gpu.staging`),
        made once; None where the context is not EGL's (a window's), which cannot share."""
        if self._stager is None:
            try:
                self._stager = TextureStager(self.ctx)
            except GLError:
                self._stager = False
            else:
                self._stager.prepare = self._plan_ahead
        return self._stager or None

    def _plan_ahead(self, volume: Volume, upload: VolumeUpload) -> dict:
        """Planning's cache for a series' next step, computed on the reader's thread (NumPy
        only): its occupied blocks for the last frame's transfer function and settings."""
        if self._scene_settings is None or volume._blocks is None:
            return {}
        tf, s = self._scene_settings
        info = volume_info(volume, upload, volume._blocks, need_blocks=False, cache={})
        warm_occupancy(info, tf, s)
        return info.cache

    def _swap_staged(self, info, whole: bool) -> None:
        """Draw with the texture a series' reader filled with the volume just held, the one
        drawn with before becoming the reader's next spare; or, as playback starts, give the
        reader its first spare. Only for a volume drawn whole in one texture (else the reader
        is told not to wait for a spare)."""
        stager = self._stager
        if not stager:
            return
        slot = self._slot
        staged = stager.take(slot.data)
        whole = whole and info.layout is None and not is_lazy(slot.volume.data)
        if not whole:
            stager.decline()
        if staged is not None and (not whole or staged.spec != info.texture):
            stager.offer(staged.texture, staged.spec)  # not this frame's format: a spare again
            staged = None
        if staged is not None:
            old = self.executor.adopt("volume", info.texture, slot.key, staged.texture)
            if old is not None:  # written once the frames drawn with it are done (a fence)
                stager.offer(old, info.texture, drawn=True)
        elif whole and stager.wants_spare:
            stager.offer(self.executor.pool.create(info.texture), info.texture)

    def _choice(self, setting: str) -> bool:
        """An ``"auto"`` / ``"gpu"`` setting: the GPU, or with ``"auto"`` the GPU on a
        hardware driver only (a software one runs the GPU's work on the CPU cores)."""
        if setting == "auto":
            return not self._on_cpu
        return setting == "gpu"

    def _gpu_cut(self, m) -> bool:
        """Whether the frame's slice polygons, or its covers, are made on the GPU:
        :attr:`slice_cut`, whose ``"auto"`` is the GPU on a hardware driver and, for a method
        whose covers the GPU makes once per group (fused MSPP, slab.geom), on a software one
        too (cheaper there than NumPy's hulls)."""
        if self._slice_cut == "auto" and m.gpu_covers:
            return True
        return self._choice(self._slice_cut)

    def _gpu_blocks(self) -> bool:
        return self._choice(self._occupancy)

    def _blocks(self, volume: Volume, upload: VolumeUpload, info) -> tuple:
        """The per-block min / max of the volume held (:attr:`occupancy` says where): on the
        GPU, the volume texture is filled here (the frame then finds it resident) and
        reduced by a compute pass."""
        if info.layout is not None or not self._gpu_blocks():
            return block_min_max(volume.data, upload.texel_scale)
        if not gpu_exact(upload, volume):
            return block_min_max(volume.data, upload.texel_scale)
        slot = self._slot
        texture = self.executor.external_texture("volume", info.texture, slot.key, slot.voxels)
        if self._reducer is None:
            self._reducer = BlockReducer(self.ctx, SHADERS)
        return self._reducer.min_max(texture, volume.dims, upload)

    def execute(
        self, plan: FramePlan, *, volume: Volume | None = None, readback: bool = True
    ) -> np.ndarray | None:
        """Replay ``plan`` (from :meth:`plan`) on this renderer's context.

        Parameters
        ----------
        plan : FramePlan
        volume : Volume, optional
            The volume the plan was made for, when it is not the one this renderer last
            planned with (a plan made by another renderer or process).
        readback : bool
            Read the image back (default); ``False`` leaves it in :attr:`framebuffer`.

        Returns
        -------
        numpy.ndarray or None
            ``(H, W, 4)`` uint8 sRGB, row 0 at the top (None without ``readback``);
            :attr:`stats` holds the frame's :class:`FrameStats`.
        """
        t0 = time.perf_counter()
        if self.ctx is None:
            raise InputError("this Renderer was released; create a new one")
        self._make_current()
        slot = self._slot
        if volume is not None:
            v = self._volume(volume, None)
            want = plan.bricks.layout.dims if plan.bricks else plan.textures["volume"].size
            slot.hold(v if v.dims == tuple(want) else self.fit_volume(v))
        elif plan.external.get("volume") != slot.key:
            raise InputError(
                "this plan was made for a volume this renderer does not hold;"
                " pass it: execute(plan, volume=...)"
            )
        dims = plan.bricks.layout.dims if plan.bricks else tuple(plan.textures["volume"].size)
        if slot.volume.dims != tuple(dims):
            raise InputError(
                f"the plan is for a {' x '.join(map(str, dims))} volume, got"
                f" {' x '.join(map(str, slot.volume.dims))}"
            )

        content = slot.voxels if plan.bricks is None else slot.array
        sources = {"volume": (slot.key, content)}
        f = plan.frame
        if self.profile:  # every pass timed on its own
            timer = PassTimer(self.ctx)
            self.ctx.finish()
            fbo = self.executor.execute(plan, sources, timer, self.frame_hook)
            timer.close()
            submit = (time.perf_counter() - t0) * 1e3
            breakdown = timer.times
            gpu_ms = sum(breakdown.values())
        else:
            begun = time.perf_counter()
            with self._query:
                fbo = self.executor.execute(plan, sources, hook=self.frame_hook)
            submit = (time.perf_counter() - t0) * 1e3
            breakdown = None
            gpu_ms = self._gpu_ms(begun)
        self._output = fbo
        self._last = plan
        image = None
        if readback:
            w, h = f.size
            data = fbo.read(components=4, alignment=1)
            image = np.frombuffer(data, dtype=np.uint8).reshape(h, w, 4)[::-1].copy()
        plan_ms = plan.meta.get("plan_ms", float("nan"))
        lv = plan.meta.get("light_volume")
        passes, draw_calls, switches = plan.counts()
        self.stats = FrameStats(
            method=f.method,
            slices=plan.meta.get("slices", f.stack.count),
            slices_per_pass=f.n,
            shadows=f.shadows or f.light_volume,
            size=f.size,
            light_size=f.light_size,
            passes=passes,
            target_switches=switches,
            draw_calls=draw_calls,
            gpu_ms=gpu_ms,
            breakdown=breakdown,
            wall_ms=(time.perf_counter() - t0) * 1e3,
            buffer_bytes=sum(s.nbytes for s in plan.textures.values() if s.target),
            plan_ms=plan_ms,
            submit_ms=submit,
            volume_bytes=self.executor.pool.resident_bytes(("volume", "bricks")),
            light_volume_bytes=lv.nbytes if lv is not None else 0,
            light_volume_built=self.executor.built,
            light_volume_ms=self.executor.last_build_ms if self.executor.built else float("nan"),
            light_volume_shape=tuple(lv.spec.size) if lv is not None else (),
        )
        return image

    def render(
        self,
        volume: Volume,
        *,
        readback: bool = True,
        overlays: Sequence[str] | str = (),
        **kwargs,
    ) -> np.ndarray | None:
        """Render one frame: :meth:`plan`, then :meth:`execute`.

        Parameters
        ----------
        volume : Volume, numpy.ndarray, dask array or xarray.DataArray
            The data (:func:`mspp.arrays.as_volume`: ``[z][y][x]``, a boolean mask as 0 / 1,
            a DataArray's coordinates give the spacing); uploaded once and reused while the
            same array is passed.
        tf : TransferFunction or str, optional
            Transfer function, preset or matplotlib colour-map name (default ``grayscale``).
        window : (lo, hi) or str, optional
            The value window: numbers, ``auto``, ``full`` or a preset name
            (:data:`mspp.windows.WINDOW_PRESETS`). Default: the volume's own window, else the
            data range of an imported transfer function, else ``auto``, as the CLI chooses
            (:func:`mspp.windows.choose_window`).
        spacing : (sx, sy, sz), optional
            The voxel size, replacing the volume's (or the coordinates').
        camera : Camera, optional
            Default :class:`Camera`.
        light : DirectionalLight or PointLight, optional
            Default :class:`DirectionalLight`. A :class:`PointLight` must lie outside the
            volume's bounding sphere.
        illumination : Illumination, optional
            Translucency, shadow tint and local shading (default: hard grey shadows, no
            local shading).
        method, slices, quality, slices_per_pass, shadows, light_volume, light_volume_divisor, \
background, transparent, light_size, precision, early_termination, skip_empty, preintegrate, \
max_volume_mib, brick_size, crop, clip_planes
            Override the :class:`RenderSettings` fields of the same names (``slices``,
            ``slices_per_pass`` and ``light_size`` also take ``"auto"``, their default: from
            the volume, the method and the image; :attr:`stats` reports what a frame used;
            ``crop``: ``(x0, x1, y0, y1, z0, z1)``, fractions of the box; ``clip_planes``:
            planes ``(nx, ny, nz, d)`` keeping ``dot(n, p) + d >= 0`` in the volume's frame).
        size : tuple of int, optional
            Image size; changes this renderer's size.
        meshes : sequence of Mesh
            Opaque meshes in the scene: drawn with correct depth against the volume, shadowed
            by it and shadowing it (shadowed methods with shadows on).
        ground : Ground or bool, optional
            A ground plane under the volume (``True``: the default :class:`Ground`).
        readback : bool
            Read the image back to the CPU (default). ``False`` leaves it only in
            :attr:`framebuffer` (the viewer blits it to its window) and returns ``None``.
        overlays : sequence of str or str
            Overlays composited over the image read back (:mod:`mspp.overlays`): any of
            ``colorbar``, ``scale`` and ``axes``, or a comma list of them; default none.

        Returns
        -------
        numpy.ndarray or None
            ``(H, W, 4)`` uint8 sRGB image, row 0 at the top (``None`` without ``readback``);
            alpha 255, or with ``transparent=True`` the volume's opacity (straight colour).
            :attr:`stats` holds the frame's :class:`FrameStats`.
        """
        from .overlays import draw, parse_overlays

        overlays = parse_overlays(overlays)
        plan = self.plan(volume, **kwargs)
        image = self.execute(plan, readback=readback)
        self.stats = replace(self.stats, wall_ms=self.stats.wall_ms + plan.meta["plan_ms"])
        if overlays and image is not None:
            image = draw(image, *self._planned, overlays)
        return image


def _nested_tuple(value):
    """Lists (and arrays) of numbers, or of lists of numbers, as tuples."""
    try:
        return tuple(_nested_tuple(v) if np.ndim(v) else v for v in value)
    except TypeError:
        return value


def render(volume, *, size: Sequence[int] = (512, 512), **kwargs) -> np.ndarray:
    """Render one image with a temporary :class:`Renderer` (keywords as :meth:`Renderer.render`).

    Returns an ``(H, W, 4)`` uint8 sRGB array.
    """
    with Renderer(size=size) as r:
        return r.render(volume, **kwargs)
