"""The executor: replays a frame plan on a GL context.

It knows no method. For a plan it makes the declared resources resident (creating, re-creating
and releasing them through :class:`~mspp.gpu.resources.ResourcePool`), uploads what changed
(the frame's uniform block, vertex data, texture data), compiles and checks the programs, and
then walks the command rows: bind the target when it changes, set the blend and depth state
when it changes, bind the textures and images a pass reads when they change, clear, draw the
row's vertex range, and issue a barrier where the pass asks for one. A pass sets no uniforms:
every constant is in the uniform block, uploaded once per frame.

Programs are checked when they are built: a loose uniform (one outside the uniform block) is an
error, as is a sampler or image whose name is not in the binding tables or whose binding in the
source differs from the table; a uniform block must be the declared one, of the declared size.
A pass template must provide exactly the samplers and images its program reads, besides the
frame's own (:attr:`~mspp.plan.FramePlan.frame_textures`).
"""

from __future__ import annotations

import time
from collections import deque
from itertools import starmap
from operator import call
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import moderngl
import numpy as np

from ..bricks import GHOST
from ..progress import Bar
from ..recent import Recent
from ..errors import ShaderError
from .block import UniformBlock
from .resources import ResourcePool
from .shader import ShaderLibrary

# Blend states by name: ((src factor, dst factor), equation).
BLEND = {
    # front-to-back "under": C += (1 - A) * a * c, A += (1 - A) * a
    "under": ((moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE), moderngl.FUNC_ADD),
    # back-to-front "over": C = a * c + (1 - a) * C
    "over": ((moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA), moderngl.FUNC_ADD),
    # attenuation: dst = dst * src
    "multiply": ((moderngl.ZERO, moderngl.SRC_COLOR), moderngl.FUNC_ADD),
    # accumulation: dst = dst + src
    "add": ((moderngl.ONE, moderngl.ONE), moderngl.FUNC_ADD),
    # maximum
    "max": ((moderngl.ONE, moderngl.ONE), moderngl.MAX),
}

_SAMPLER_TYPES = {0x8B5D, 0x8B5E, 0x8B5F, 0x8B60, 0x8DC0, 0x8DC1, 0x8B62, 0x8DC4}
_IMAGE_TYPES = range(0x904C, 0x906D)
_IMAGE_2D_ARRAY = 0x9053
_IMAGE_3D = 0x904E
_PAD = {"1i": "4x", "2f": "8x", "3f": "12x", "4f": "16x"}


@dataclass
class _Built:
    """A compiled program and what it reads: binding unit -> sampler / image name."""

    program: moderngl.Program
    samplers: dict[int, str]
    images: dict[int, str]


@dataclass
class _Prepared:
    """A pass template resolved to GL objects for one plan."""

    kind: str
    fbo: moderngl.Framebuffer
    clear_only: bool
    state: tuple | None
    vao: moderngl.VertexArray | None
    textures: tuple
    images: tuple
    clear: tuple | None
    clear_depth: float | None
    barrier: bool


class PassTimer:
    """Per-pass timing: each pass bracketed by ``glFinish`` and timed on the CPU clock.

    Timer queries cannot be trusted per pass on a deferred renderer: llvmpipe bins a pass's
    draws and rasterises them at a later flush, outside the query (measured: a 240 ms
    view-aligned pass timed as 4 ms).
    """

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.times: dict[str, float] = {}
        self._kind: str | None = None
        self._t0 = 0.0

    def __call__(self, kind: str) -> None:
        self.close()
        self._kind = kind
        self._t0 = time.perf_counter()

    def close(self) -> None:
        if self._kind is not None:
            self.ctx.finish()
            ms = (time.perf_counter() - self._t0) * 1e3
            self.times[self._kind] = self.times.get(self._kind, 0.0) + ms
            self._kind = None


_TRIANGLES = moderngl.TRIANGLES
_BARRIER = (moderngl.ALL_BARRIER_BITS, False)


class _Replay:
    """The GL calls of a frame's rows, each row's found once per frame for the GL state it
    meets (:meth:`step`): the state the executor tracks (bound framebuffer, enabled flags,
    blend function and equation, textures and images by unit) is interned as a number, and
    ``memo[(state, template)]`` holds the calls that row makes from that state (only the
    changes: a framebuffer, blend state, texture or image already bound is not bound again;
    the pass's clear), the state after them, its draw and its barrier. The calls go to
    moderngl's C objects (``.mglo``) directly, bound methods with their arguments: each call a
    tuple ``(function, *arguments)``, which ``starmap(operator.call, ...)`` makes in C."""

    def __init__(self, ctx, prepared, frame_textures, textures, flush, barrier=None):
        self.ctx = ctx
        self.prepared = prepared
        self.flush = flush
        # the executor's barrier (called without arguments), else moderngl's with its bits
        self.barrier = (barrier,) if barrier is not None else (ctx.mglo.memory_barrier, *_BARRIER)
        self.memo: dict = {}
        self._states: list[tuple] = []
        self._ids: dict[tuple, int] = {}
        self._fbos: dict[int, moderngl.Framebuffer] = {}
        bound = tuple(sorted((unit, id(textures[role])) for unit, role in frame_textures))
        # (framebuffer, flags, blend function, blend equation, textures, images): None unknown
        self.start = self._intern((None, None, None, None, bound, ()))

    def _intern(self, state: tuple) -> int:
        sid = self._ids.get(state)
        if sid is None:
            sid = self._ids[state] = len(self._states)
            self._states.append(state)
        return sid

    def unbound(self, sid: int) -> int:
        """The state ``sid`` with the framebuffer unknown (a hook bound its own)."""
        return self._intern((None, *self._states[sid][1:]))

    def step(self, sid: int, t: int) -> tuple:
        """The entry of ``memo`` for template ``t`` met in state ``sid``."""
        fbo_id, flags, func, eq, bound, images = self._states[sid]
        p = self.prepared[t]
        calls = []
        if p.clear_only:
            depth = 1.0 if p.clear_depth is None else p.clear_depth
            calls.append((p.fbo.mglo.clear, *p.clear, depth, None))
            self.memo[sid, t] = entry = (tuple(calls), sid, None, None)
            return entry
        mctx = self.ctx.mglo
        if id(p.fbo) != fbo_id:
            if fbo_id is not None and self.flush is not None:
                calls.append((self.flush,))  # the last target's draws rasterised
            calls.append((p.fbo.mglo.use,))
            fbo_id = id(p.fbo)
            self._fbos[fbo_id] = p.fbo
        new_flags, new_func, new_eq = p.state
        if new_flags != flags:
            calls.append((mctx.enable_only, new_flags))
            flags = new_flags
        if new_func is not None and new_func != func:
            calls.append((setattr, mctx, "blend_func", tuple(new_func)))
            func = new_func
        if new_eq is not None and new_eq != eq:
            calls.append((setattr, mctx, "blend_equation", (new_eq,)))
            eq = new_eq
        units = dict(bound)
        for unit, tex in p.textures:
            if units.get(unit) != id(tex):
                calls.append((tex.mglo.use, unit))
                units[unit] = id(tex)
        held = dict(images)
        for unit, tex, r, w in p.images:
            if held.get(unit) != id(tex):
                calls.append((tex.mglo.bind, unit, r, w, 0, 0))
                held[unit] = id(tex)
        if p.clear is not None:
            calls.append((p.fbo.mglo.clear, *p.clear, 1.0, None))
        state = (fbo_id, flags, func, eq, tuple(sorted(units.items())), tuple(sorted(held.items())))
        after = self.barrier if p.barrier else None
        entry = (tuple(calls), self._intern(state), p.vao.mglo.render, after)
        self.memo[sid, t] = entry
        return entry

    def compile(self, rows, stops, stream, hook, timer, executor) -> tuple[list, object]:
        """The frame's calls in order, ``(function, *arguments)`` each, and the framebuffer
        bound last (None: none). ``stops`` holds the rows before which bricks stream through
        the atlas (``stream``) or ``hook`` runs; ``timer`` is called before every pass."""
        memo, step = self.memo, self.step
        sid = self.start
        out: list = []
        add, extend = out.append, out.extend
        kinds = [p.kind if p.vao is not None else None for p in self.prepared]
        for i, (t, first, count) in enumerate(rows[["template", "first", "count"]].tolist()):
            if stops and i in stops:
                if i in stream:  # bricks stream through the atlas: those this row reads
                    add((executor._fill_atlas, stream[i]))
                if hook is not None and i in hook.rows:
                    add((hook, i, executor))
                    sid = self.unbound(sid)  # the hook may have bound another framebuffer
            if timer is not None and kinds[t] is not None:
                add((timer, kinds[t]))
            entry = memo.get((sid, t))
            if entry is None:
                entry = step(sid, t)
            calls, sid, draw, after = entry
            extend(calls)
            if count and draw is not None:
                add((draw, _TRIANGLES, count, first, -1))
            if after is not None:
                add(after)
        if hook is not None and len(rows) in hook.rows:  # after the last row
            add((hook, len(rows), executor))
            sid = self.unbound(sid)
        return out, self._fbos.get(self._states[sid][0])


def _signature(p: _Prepared) -> tuple:
    """What a prepared pass's calls are made of, by object identity."""
    return (
        p.clear_only,
        id(p.fbo),
        p.state,
        id(p.vao),
        tuple((u, id(t)) for u, t in p.textures),
        tuple((u, id(t), r, w) for u, t, r, w in p.images),
        p.clear,
        p.clear_depth,
        p.barrier,
    )


_COMPILED = 16
"""Compiled frames an executor keeps (a viewer's preview and still frames, the benchmark's
interleaved cases)."""


class Executor:
    """Replays :class:`~mspp.plan.FramePlan` objects on ``ctx``.

    Parameters
    ----------
    ctx : moderngl.Context
    shaders : ShaderLibrary
        Where the plans' program files are composed from.
    samplers, images : mapping of str to int
        Every sampler / image name a shader may declare, and the unit its source must fix.
    block : UniformBlock
        The frame block every plan's ``uniforms`` are packed as.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        shaders: ShaderLibrary,
        samplers: Mapping[str, int],
        images: Mapping[str, int],
        block: UniformBlock,
    ):
        self.ctx = ctx
        self.shaders = shaders
        self.samplers = dict(samplers)
        self.images = dict(images)
        self.block = block
        self.pool = ResourcePool(ctx)
        self._programs: dict = {}
        self._vaos: dict = {}
        self._checked: set = set()
        self._uploaded: dict[str, tuple[object, object]] = {}  # role -> (object, key)
        self._ubo = ctx.buffer(reserve=block.size)
        self._states: dict = {}
        self._compiled = Recent(_COMPILED)  # the calls of recent frames by what they were made from
        self.keep_plans = 1  # resources of the last this many plans stay resident
        self._recent: deque = deque()
        self.textures: dict = {}  # the last plan's texture objects by role
        self.framebuffers: dict = {}
        self._atlas: dict | None = None  # a brick atlas's slots (_fill_atlas)
        self.brick_uploads = 0  # bricks written into an atlas, ever (tests, statistics)
        self.upload_seconds = 0.0  # spent making volume content resident, ever: reading or
        # converting it (a lazy volume's bricks from their chunks) and writing the textures
        self.peak_resident_bricks = 0  # the most bricks one fill needed resident, ever
        self._bricks: tuple | None = None  # this frame's (plan, atlas, table, key, content)
        self.derived_builds = 0  # plans run to compute a derived texture, ever (tests)
        self.last_build_ms = 0.0  # the last such run's time, ms (ended by glFinish)
        self.built = False  # whether the last execute ran one
        # called at each change of render target and at the frame's end (the renderer's
        # glFlush without Python's lock, mspp.gpu.egl.flusher; None: not called)
        self.flush: Callable[[], None] | None = None
        # called for a pass's memory barrier instead of moderngl's (the renderer's
        # glMemoryBarrier without Python's lock, mspp.gpu.egl.barrier; None: moderngl's)
        self.barrier: Callable[[], None] | None = None

    # -- programs ----------------------------------------------------------------------------

    def program(self, ref) -> _Built:
        """The compiled, checked program of a :class:`~mspp.plan.Program` reference."""
        built = self._programs.get(ref)
        if built is None:
            vs = self.shaders.compose(ref.vert, **dict(ref.vert_defines))
            gs = None
            if ref.geom is not None:
                gs = self.shaders.compose(ref.geom, **dict(ref.geom_defines))
            fs = self.shaders.compose(ref.frag, **dict(ref.defines))
            prog = self.ctx.program(vertex_shader=vs, geometry_shader=gs, fragment_shader=fs)
            try:
                built = self._check(prog, ref)
            except ShaderError:
                prog.release()
                raise
            self._programs[ref] = built
        return built

    def _check(self, prog: moderngl.Program, ref) -> _Built:
        samplers, images = {}, {}
        for name in prog:
            member = prog[name]
            if isinstance(member, moderngl.UniformBlock):
                if name != self.block.name or member.size != self.block.size:
                    raise ShaderError(
                        f"{ref}: uniform block {name} ({member.size} bytes) is not the frame"
                        f" block {self.block.name} ({self.block.size} bytes)"
                    )
                continue
            if not isinstance(member, moderngl.Uniform):
                continue
            if member.gl_type in _SAMPLER_TYPES:
                table, out, what = self.samplers, samplers, "sampler"
            elif member.gl_type in _IMAGE_TYPES:
                table, out, what = self.images, images, "image"
            else:
                raise ShaderError(
                    f"{ref} declares uniform {name}, which nothing provides: frame constants"
                    f" belong in the {self.block.name} block"
                )
            if name not in table:
                raise ShaderError(f"{ref}: {what} {name} has no fixed binding")
            unit = table[name]
            got = member.value
            got = got[0] if isinstance(got, tuple | list) else got
            # moderngl 5.13 reads (and writes) an image2DArray or image3D uniform as another
            # type: its value is garbage there, the layout binding in the source is what holds
            if member.gl_type not in (_IMAGE_2D_ARRAY, _IMAGE_3D) and got != unit:
                raise ShaderError(f"{ref}: {what} {name} is bound to {got}, not {unit}")
            for j in range(member.array_length):
                out[unit + j] = name
        return _Built(prog, samplers, images)

    def _check_pass(self, p, built: _Built, frame_units: set[int]) -> None:
        given = {u for u, _ in p.textures}
        reads = set(built.samplers)
        missing = reads - given - frame_units
        extra = given - reads
        if missing or extra:
            parts = []
            if missing:
                parts.append(
                    "reads " + ", ".join(f"{built.samplers[u]} ({int(u)})" for u in sorted(missing))
                )
                parts[-1] += " but the pass provides none"
            if extra:
                parts.append(f"the pass provides units {sorted(map(int, extra))} it does not read")
            raise ShaderError(f"pass {p.kind} with {p.program}: {'; '.join(parts)}")
        given_images = {u for u, _, _ in p.images}
        if given_images != set(built.images):
            raise ShaderError(
                f"pass {p.kind} with {p.program}: images {sorted(built.images)} read,"
                f" {sorted(given_images)} provided"
            )

    def _vao(self, built: _Built, ref, geometry: str, plan) -> moderngl.VertexArray:
        key = (ref, geometry, self.pool.generation)
        vao = self._vaos.get(key)
        if vao is None:
            prog = built.program
            attrs = () if geometry == "fullscreen" else plan.vertices[geometry].attributes
            if not attrs:  # the vertex shader makes its vertices from gl_VertexID
                vao = self.ctx.vertex_array(prog, [])
            else:
                fmt = " ".join(f if n in prog else _PAD[f] for n, f in attrs)
                used = [n for n, _ in attrs if n in prog]
                vao = self.ctx.vertex_array(prog, [(self.pool.get_buffer(geometry), fmt, *used)])
            self._vaos[key] = vao
        return vao

    def _state(self, blend: str | None, depth: bool) -> tuple:
        key = (blend, depth)
        state = self._states.get(key)
        if state is None:
            flags = (moderngl.BLEND if blend else 0) | (moderngl.DEPTH_TEST if depth else 0)
            state = self._states[key] = (flags, *(BLEND[blend] if blend else (None, None)))
        return state

    # -- a frame -----------------------------------------------------------------------------

    def prepare(self, plan, sources: Mapping[str, tuple]) -> list[_Prepared]:
        """Make ``plan``'s resources resident and current; resolve its templates.

        ``sources`` maps each external texture role to ``(key, content)``: ``content()``
        returns the array, called only when ``key`` differs from what the texture holds.
        What neither this plan nor the previous ``keep_plans - 1`` declared is released."""
        pool = self.pool
        used = (
            set(plan.textures.items()),
            set(plan.framebuffers.items()),
            {n for n, vd in plan.vertices.items() if vd.records is not None},  # buffers
            {(p.program, p.geometry) for p in plan.passes if p.program is not None},
        )
        self._recent.append(used)
        while len(self._recent) > max(self.keep_plans, 1):
            self._recent.popleft()
        keep = [set().union(*parts) for parts in zip(*self._recent, strict=True)]
        pool.retain(keep[0], keep[1], keep[2])
        held = keep[0] | {("vertices", n) for n in keep[2]}
        self._uploaded = {k: v for k, v in self._uploaded.items() if k in held}
        objs = {}
        for role, spec in plan.textures.items():
            obj = objs[role] = pool.texture(role, spec)
            if plan.bricks is not None and role in ("volume", "bricks"):
                continue  # filled below, brick by brick
            if role in plan.data:
                self._upload((role, spec), obj, *plan.data[role])
            elif role in plan.external:
                if role not in sources:
                    raise KeyError(f"the plan needs the content of texture {role!r}")
                key, content = sources[role]
                if self._uploaded.get((role, spec), (None, None)) != (obj, key):
                    t0 = time.perf_counter()
                    self._upload((role, spec), obj, content(), key)
                    self.upload_seconds += time.perf_counter() - t0
        if plan.bricks is None:
            self._atlas = self._bricks = None  # nor the CPU array the last atlas was cut from
        else:
            if "volume" not in sources:
                raise KeyError("the plan needs the content of texture 'volume'")
            self._bricks = (plan, objs["volume"], objs["bricks"], *sources["volume"])
            if plan.bricks.schedule is None:
                self._fill_atlas(plan.bricks.needed)
        fbos = {
            name: pool.framebuffer(name, spec, plan.textures)
            for name, spec in plan.framebuffers.items()
        }
        for name, vd in plan.vertices.items():
            if vd.records is None:
                continue
            had = self._uploaded.get(("vertices", name))
            if vd.key is None or had is None or had[1] != vd.key:
                buf = pool.buffer(name, vd.records)
                self._uploaded["vertices", name] = (buf, vd.key)
        self.textures, self.framebuffers = objs, fbos

        frame_units = {u for u, _ in plan.frame_textures}
        prepared = []
        for p in plan.passes:
            fbo = fbos[p.target]
            if p.program is None:
                prepared.append(
                    _Prepared(p.kind, fbo, True, None, None, (), (), p.clear, p.clear_depth, False)
                )
                continue
            built = self.program(p.program)
            if p not in self._checked:
                self._check_pass(p, built, frame_units)
                self._checked.add(p)
            prepared.append(
                _Prepared(
                    p.kind,
                    fbo,
                    False,
                    self._state(p.blend, p.depth),
                    self._vao(built, p.program, p.geometry, plan),
                    tuple((u, objs[r]) for u, r in p.textures),
                    tuple((u, objs[r], "r" in a, "w" in a) for u, r, a in p.images),
                    p.clear,
                    p.clear_depth,
                    p.barrier,
                )
            )
        live = {(ref, geometry, pool.generation) for ref, geometry in keep[3]}
        for key in [k for k in self._vaos if k not in live]:
            self._vaos.pop(key).release()
        return prepared

    def _fill_atlas(self, needed) -> None:
        """Put the bricks ``needed`` into slots of the frame's atlas (those already there
        stay; a slot whose brick is not needed now is reused, least recently used first) and
        write its table: each brick's offset from voxel to atlas coordinates, w 1 where it is
        resident (mspp/bricks.py, common.glsl)."""
        plan, atlas, table, key, content = self._bricks
        bp = plan.bricks
        layout = bp.layout
        state = self._atlas
        if state is None or state["atlas"] is not atlas or state["key"] != (key, layout):
            state = self._atlas = {"atlas": atlas, "key": (key, layout), "slots": {}, "tick": 0}
        slots: dict[int, list] = state["slots"]  # brick -> [slot, last frame used]
        state["tick"] += 1
        tick = state["tick"]
        needed = np.asarray(needed).tolist()
        wanted = set(needed)
        if state.get("wanted") == wanted:
            return
        state["wanted"] = wanted
        used = {v[0] for v in slots.values()}
        free = [i for i in range(bp.capacity) if i not in used]
        stale = sorted((v[1], b) for b, v in slots.items() if b not in wanted)
        array = None
        sx, sy, _ = bp.slots
        bar = Bar("uploading bricks", sum(1 for b in needed if b not in slots))
        done = 0
        for b in needed:
            entry = slots.get(b)
            if entry is None:
                t0 = time.perf_counter()
                if free:
                    slot = free.pop(0)
                else:
                    slot = slots.pop(stale.pop(0)[1])[0]
                if array is None:
                    array = state.get("array")
                    if array is None:
                        array = state["array"] = content()
                brick = layout.extract(array, b)
                cell = (slot % sx, (slot // sx) % sy, slot // (sx * sy))
                at = [c * w for c, w in zip(cell, layout.slot, strict=True)]
                nz, ny, nx = brick.shape[:3]
                atlas.write(brick, viewport=(*at, nx, ny, nz), alignment=1)
                self.brick_uploads += 1
                self.upload_seconds += time.perf_counter() - t0
                done += 1
                bar(done)
                entry = slots[b] = [slot, tick]
            entry[1] = tick
        bar.close()
        gx, gy, gz = layout.grid
        rows = np.zeros((gz, gy, gx, 4), dtype=np.float32)
        flat = rows.reshape(-1, 4)
        for b, (slot, _) in slots.items():
            if b not in wanted:
                continue
            cell = np.array([slot % sx, (slot // sx) % sy, slot // (sx * sy)])
            origin = np.asarray(layout.origin(b))
            flat[b, :3] = cell * np.asarray(layout.slot) + GHOST - origin
            flat[b, 3] = 1.0
        table.write(rows)
        resident = sum(1 for b in slots if b in wanted)
        self.peak_resident_bricks = max(self.peak_resident_bricks, resident)

    def external_texture(self, role: str, spec, key, content: Callable[[], np.ndarray]):
        """The pool's texture of ``role`` as ``spec``, holding the content named ``key`` (filled
        from ``content()`` unless it already holds it): a frame that then declares it finds it
        resident and does not upload it again (the renderer computes a new volume's
        empty-space blocks from it before planning, :mod:`mspp.gpu.occupancy`)."""
        obj = self.pool.texture(role, spec)
        if self._uploaded.get((role, spec), (None, None)) != (obj, key):
            self._upload((role, spec), obj, content(), key)
        return obj

    def adopt(self, role: str, spec, key, obj):
        """Make ``obj``, a texture as ``spec`` filled elsewhere (:mod:`.staging`), the pool's
        texture of ``role``, holding the content named ``key``; returns the one it replaces
        (now the caller's) or None."""
        old = self.pool.swap(role, spec, obj)
        self._uploaded[role, spec] = (obj, key)
        return old if old is not obj else None

    def _upload(self, key_of: tuple, obj, array: np.ndarray, key) -> None:
        if self._uploaded.get(key_of, (None, None)) != (obj, key):
            obj.write(np.ascontiguousarray(array))
            self._uploaded[key_of] = (obj, key)

    def execute(
        self,
        plan,
        sources: Mapping[str, tuple] | None = None,
        timer: Callable[[str], None] | None = None,
        hook=None,
    ) -> moderngl.Framebuffer:
        """Replay ``plan``; ``sources`` gives the content of its external textures
        (:meth:`prepare`). Returns the output framebuffer. ``timer`` is called with the
        pass kind before every pass (:class:`PassTimer`). ``hook`` (sort-last rendering,
        :class:`mspp.mpi.FrameSync`) is called as ``hook(i, self)`` before each row ``i`` of
        ``hook.rows`` (after the last row where ``i`` is the number of rows): it may read and
        write the frame's textures (:attr:`textures`).

        A texture of :attr:`~mspp.plan.FramePlan.derived` that does not hold its key
        (:meth:`stale`) is computed first, by running the plan that builds it (with the hook
        ``hook.for_build(build)``)."""
        sources = sources or {}
        self.built = False
        stale = self.stale(plan)
        for role, (key, build) in plan.derived.items():
            if role in stale:
                t0 = time.perf_counter()
                self.execute(build, sources, timer, None if hook is None else hook.for_build(build))
                self.ctx.finish()
                self.last_build_ms = (time.perf_counter() - t0) * 1e3
                spec = plan.textures[role]
                self._uploaded[role, spec] = (self.pool.get(role, spec), key)
                self.derived_builds += 1
                self.built = True
        prepared = self.prepare(plan, sources)
        ctx = self.ctx
        self._ubo.write(plan.uniforms)
        self._ubo.bind_to_uniform_block(self.block.binding)
        ctx.depth_func = "<"
        for unit, role in plan.frame_textures:
            self.textures[role].use(unit)
        stream = {} if plan.bricks is None else dict(plan.bricks.schedule or ())
        stops = stream if hook is None else {**stream, **dict.fromkeys(hook.rows)}
        key = None
        if not stops and timer is None:  # the same rows on the same objects: the same calls
            frame = tuple(id(self.textures[r]) for _, r in plan.frame_textures)
            key = (plan.rows.tobytes(), frame, self.barrier, *map(_signature, prepared))
        compiled = self._compiled.get(key) if key is not None else None
        if compiled is None:
            replay = _Replay(
                ctx, prepared, plan.frame_textures, self.textures, self.flush, self.barrier
            )
            calls, fbo = replay.compile(plan.rows, stops, stream, hook, timer, self)
            compiled = (calls, fbo, prepared, dict(self.textures))  # (these keep the ids)
            if key is not None:
                self._compiled.put(key, compiled)
        deque(starmap(call, compiled[0]), maxlen=0)  # each (function, *arguments), in C
        if self.flush is not None:
            self.flush()
        if compiled[1] is not None:
            ctx.fbo = compiled[1]  # moderngl's record of the bound framebuffer, as use() sets it
        return self.framebuffers[plan.output]

    def stale(self, plan) -> list[str]:
        """The roles of ``plan``'s derived textures that do not hold their keys: those
        :meth:`execute` will build."""
        out = []
        for role, (key, _) in plan.derived.items():
            spec = plan.textures[role]
            obj = self.pool.find(role, spec)
            if obj is None or self._uploaded.get((role, spec), (None, None)) != (obj, key):
                out.append(role)
        return out

    def invalidate(self, role: str) -> None:
        """Forget what the texture ``role`` holds, so that the next frame deriving it builds
        it again (sort-last ranks that must build together, :mod:`mspp.mpi`)."""
        for k in [k for k in self._uploaded if isinstance(k, tuple) and k[:1] == (role,)]:
            del self._uploaded[k]

    def release(self) -> None:
        """Free every GL object: vertex arrays, programs, resources, the uniform buffer."""
        for vao in self._vaos.values():
            vao.release()
        for built in self._programs.values():
            built.program.release()
        self._vaos, self._programs, self._checked = {}, {}, set()
        self._compiled.clear()
        self.pool.release()
        self._ubo.release()
        self._uploaded = {}
        self._atlas = self._bricks = None
        self._recent.clear()
        self.textures, self.framebuffers = {}, {}
