"""The executor: programs checked when built, passes checked against their programs, resources
released when a frame no longer uses them (counted as live GL objects), plans replayed on
another renderer."""

from __future__ import annotations

import ctypes
import dataclasses
import pickle
import shutil
import sys
import threading
import time

import numpy as np
import pytest

import mspp
from mspp.errors import InputError, ShaderError
from mspp.frame import FRAME, IMAGES, SAMPLERS, SHADERS, Binding
from mspp.gpu import egl
from mspp.gpu.executor import Executor
from mspp.gpu.shader import ShaderLibrary

from .test_render import SYN_TF, _synthetic

_GL = ctypes.CDLL("libOpenGL.so.0")


def _deleted_program(name: int) -> bool:
    """A program flagged for deletion but still current: GL frees it when it is unbound."""
    status = ctypes.c_int(0)
    _GL.glGetProgramiv(ctypes.c_uint(name), 0x8B80, ctypes.byref(status))  # GL_DELETE_STATUS
    return bool(status.value)


def live_gl_objects(limit: int = 4096) -> dict[str, int]:
    """GL names alive in the current context, by kind (``glIs*`` over the name range)."""
    out = {}
    for kind in ("Texture", "Renderbuffer", "Framebuffer", "Buffer", "VertexArray", "Program"):
        f = getattr(_GL, f"glIs{kind}")
        f.restype, f.argtypes = ctypes.c_ubyte, [ctypes.c_uint]
        names = [name for name in range(1, limit) if f(name)]
        if kind == "Program":
            names = [n for n in names if not _deleted_program(n)]
        out[kind] = len(names)
    return out


def delta(after: dict, before: dict) -> dict:
    return {k: after[k] - before[k] for k in after}


def test_frames_release_what_they_no_longer_use(make_renderer, gl):
    """After a change of size, precision, n or method, exactly the resources the new frame
    declares are alive: textures and renderbuffers = the plan's textures, framebuffers = its
    framebuffers, buffers = its vertex buffers + the uniform buffer, vertex arrays = its
    (program, geometry) pairs. Programs stay compiled (a cache), and no more than were built."""
    base = live_gl_objects()
    vol = _synthetic()
    r = make_renderer((48, 40))
    steps = [
        dict(method="mspp", slices_per_pass=8),
        dict(method="mspp", slices_per_pass=3),
        dict(method="mspp", slices_per_pass=3, precision="float16"),
        dict(method="mspp", slices_per_pass=3, size=(20, 30)),
        dict(method="mspp-fused", slices_per_pass=16),
        dict(method="mspp-fused", slices_per_pass=16, illumination=mspp.Illumination(0.5)),
        dict(method="half-angle"),
        dict(method="view-aligned"),
        dict(method="mspp", slices_per_pass=8),
    ]
    seen_programs = set()
    for kw in steps:
        plan = r.plan(vol, tf=SYN_TF, slices=40, light_size=48, **kw)
        r.execute(plan)
        live = delta(live_gl_objects(), base)
        seen_programs |= {p.program for p in plan.passes if p.program is not None}
        vaos = {(p.program, p.geometry) for p in plan.passes if p.program is not None}
        textures = sum(
            s.kind not in ("renderbuffer", "depth_renderbuffer") for s in plan.textures.values()
        )
        assert live["Texture"] == textures, kw
        assert live["Renderbuffer"] == len(plan.textures) - textures, kw
        assert live["Framebuffer"] == len(plan.framebuffers), kw
        buffers = sum(vd.records is not None for vd in plan.vertices.values())
        assert live["Buffer"] == buffers + 1, kw  # + the frame's uniform buffer
        assert live["VertexArray"] == len(vaos), kw
        assert live["Program"] == len(seen_programs), kw
        spec_bytes = sum(s.nbytes for s in plan.textures.values() if s.target)
        assert r.stats.buffer_bytes == spec_bytes
    r.release()
    assert delta(live_gl_objects(), base) == dict.fromkeys(base, 0)


def test_surfaces_survive_a_precision_change(make_renderer):
    """The eye buffer re-created for another precision: the framebuffer that pairs it with the
    surfaces' depth follows (it used to keep the released texture, and the volume vanished)."""
    box = mspp.Mesh.box((0.3, -0.3, -0.2), (0.4, 0.2, 0.3))
    kw = dict(tf=SYN_TF, slices=32, meshes=[box], ground=True)
    vol = _synthetic()
    r = make_renderer((40, 32))
    first = r.render(vol, **kw)
    r.render(vol, precision="float16", **kw)
    again = r.render(vol, **kw)
    fresh = make_renderer((40, 32)).render(vol, **kw)
    assert np.array_equal(first, fresh) and np.array_equal(again, fresh)


def test_a_plan_replays_on_another_renderer(make_renderer):
    vol = _synthetic()
    a, b = make_renderer((40, 32)), make_renderer((40, 32))
    plan = a.plan(vol, tf=SYN_TF, slices=48, method="mspp", slices_per_pass=4)
    img = a.execute(plan)
    copy = pickle.loads(pickle.dumps(plan))
    with pytest.raises(InputError, match="execute\\(plan, volume="):
        b.execute(copy)
    assert np.array_equal(b.execute(copy, volume=vol), img)
    assert np.array_equal(a.render(vol, tf=SYN_TF, slices=48, method="mspp"), img)
    with pytest.raises(InputError, match="plan is for a"):
        b.execute(copy, volume=mspp.Volume(np.zeros((5, 6, 7), np.float32)))


def _library(tmp_path, **replace: tuple[str, str]) -> ShaderLibrary:
    """mspp's shaders copied, with ``file=(old, new)`` text replacements."""
    for name, text in SHADERS.sources().items():
        if name in replace:
            old, new = replace[name]
            assert old in text
            text = text.replace(old, new)
        (tmp_path / name).write_text(text)
    return ShaderLibrary(tmp_path, ".", SHADERS.constants, SHADERS.blocks)


def _execute(gl, library, plan):
    ex = Executor(gl, library, SAMPLERS, IMAGES, FRAME)
    try:
        ex.execute(plan, {"volume": ("v", lambda: np.zeros((4, 5, 6), np.float32))})
    finally:
        ex.release()


def _small_plan(make_renderer):
    r = make_renderer((8, 8))
    return r.plan(mspp.Volume(np.zeros((4, 5, 6), np.float32)), method="view-aligned", slices=4)


def test_a_loose_uniform_is_an_error(gl, tmp_path, make_renderer):
    lib = _library(
        tmp_path,
        **{
            "resolve.frag": (
                "out vec4 frag;",
                "out vec4 frag;\nuniform float u_gamma;",
            )
        },
    )
    # used, so the compiler keeps it
    text = (tmp_path / "resolve.frag").read_text().replace("frag = vec4(", "frag = u_gamma * vec4(")
    (tmp_path / "resolve.frag").write_text(text)
    with pytest.raises(ShaderError, match="declares uniform u_gamma, which nothing provides"):
        _execute(gl, lib, _small_plan(make_renderer))


def test_a_wrong_binding_is_an_error(gl, tmp_path, make_renderer):
    lib = _library(
        tmp_path,
        **{"resolve.frag": ("layout(binding = BINDING_EYE)", "layout(binding = 5)")},
    )
    with pytest.raises(ShaderError, match="u_eye is bound to 5, not 12"):
        _execute(gl, lib, _small_plan(make_renderer))


def test_a_pass_must_provide_what_its_program_reads(gl, make_renderer):
    plan = _small_plan(make_renderer)
    i = next(k for k, p in enumerate(plan.passes) if p.kind == "resolve")
    resolve = plan.passes[i]
    for textures, message in (
        ((), "reads u_eye \\(12\\) but the pass provides none"),
        ((*resolve.textures, (Binding.T, "eye")), "provides units \\[2\\] it does not read"),
    ):
        bad = dataclasses.replace(resolve, textures=textures)
        passes = (*plan.passes[:i], bad, *plan.passes[i + 1 :])
        with pytest.raises(ShaderError, match=message):
            _execute(gl, SHADERS, dataclasses.replace(plan, passes=passes))


def test_shader_library_reads_a_folder(tmp_path):
    shutil.copy(SHADERS.root / "fullscreen.vert", tmp_path / "fullscreen.vert")
    lib = ShaderLibrary(tmp_path, ".", {"ANSWER": 42})
    src = lib.compose("fullscreen.vert")
    assert "#define ANSWER 42" in src and "gl_VertexID" in src


def test_keep_frames_holds_what_recent_frames_declared(make_renderer):
    """With keep_frames = 2, two kinds of frame alternating keep each other's resources (the
    same objects come back) and exactly the union of their plans is alive; back at 1, the next
    frame releases the other's."""
    base = live_gl_objects()
    vol = _synthetic()
    r = make_renderer((32, 24))
    kinds = (
        dict(method="mspp", slices_per_pass=4, light_size=32),
        dict(method="mspp-fused", slices_per_pass=16, light_size=16),
    )
    r.keep_frames = 2
    plans = [r.plan(vol, tf=SYN_TF, slices=32, **kw) for kw in kinds]
    seen = {}
    for i in range(4):
        r.execute(plans[i % 2], volume=vol)
        objs = dict(r.executor.textures)
        if i >= 2:  # the same objects as two frames before: nothing re-created
            assert all(objs[k] is seen[i % 2][k] for k in objs)
        seen[i % 2] = objs
    union = set(plans[0].textures.items()) | set(plans[1].textures.items())
    live = delta(live_gl_objects(), base)
    assert live["Texture"] + live["Renderbuffer"] == len(union)
    r.keep_frames = 1
    r.execute(plans[0], volume=vol)
    live = delta(live_gl_objects(), base)
    assert live["Texture"] + live["Renderbuffer"] == len(plans[0].textures)
    with pytest.raises(InputError, match="keep_frames must be a positive integer"):
        r.keep_frames = 0


def test_voxels_come_back_for_a_new_texture(make_renderer):
    """The renderer drops its converted voxel array once uploaded; a texture made again for the
    same data (a fresh executor here) gets the voxels again and the same image."""
    vol = _synthetic()
    r = make_renderer((24, 20))
    a = r.render(vol, tf=SYN_TF, slices=24)
    r.executor.release()
    r.executor = Executor(r.ctx, SHADERS, SAMPLERS, IMAGES, FRAME)
    assert np.array_equal(r.render(vol, tf=SYN_TF, slices=24), a)


def test_a_renderer_gives_back_the_context_current_before_its_own(gl):
    """A renderer that makes its own context makes it current (moderngl draws into the current
    one) and draws as a renderer on another context does; released, the context current before
    is current again instead of the destroyed one. With none current before, none is after."""
    gl.__enter__()
    before = egl.current()
    on_gl = mspp.Renderer((8, 8), ctx=gl)
    want = on_gl.render(_synthetic(), tf=SYN_TF, slices=8)
    r = mspp.Renderer((8, 8))
    assert egl.current()[3] != before[3]
    assert np.array_equal(r.render(_synthetic(), tf=SYN_TF, slices=8), want)
    r.release()
    assert egl.current() == before
    on_gl.release()

    display = before[0]
    egl.library().eglMakeCurrent(display, None, None, None)
    try:
        assert not egl.current()[3]
        mspp.Renderer((8, 8)).release()
        assert not egl.current()[3]
    finally:
        gl.__enter__()
    assert egl.current() == before


def test_two_renderers_with_their_own_contexts_draw_in_turn(gl):
    """Two renderers that each made their own context (two notebook widgets in one kernel)
    draw in turn, each in its own context whichever was made or used last, and a renderer on
    the session's context between them: the images of each alone."""
    kw = dict(tf=SYN_TF, slices=16, method="mspp", slices_per_pass=4)
    gl.__enter__()
    on_gl = mspp.Renderer((16, 16), ctx=gl)
    want = [on_gl.render(_synthetic(), **kw, shadows=s) for s in (True, False)]
    a, b = mspp.Renderer((16, 16)), mspp.Renderer((16, 16))  # b's context is current
    try:
        for _ in range(2):
            assert np.array_equal(a.render(_synthetic(), **kw, shadows=True), want[0])
            assert np.array_equal(on_gl.render(_synthetic(), **kw, shadows=False), want[1])
            assert np.array_equal(b.render(_synthetic(), **kw, shadows=False), want[1])
        a.release()
        assert np.array_equal(b.render(_synthetic(), **kw, shadows=True), want[0])
    finally:
        a.release()
        b.release()
        on_gl.release()
        gl.__enter__()


@pytest.mark.parametrize(
    ("method", "n"), [("half-angle", None), ("mspp", 4), ("mspp-fused", 8), ("view-aligned", None)]
)
def test_a_frame_binds_only_what_changes_and_replays_its_calls(
    make_renderer, monkeypatch, method, n
):
    """The executor's calls of a frame (gpu.executor._Replay): one framebuffer bind per change
    of target (plan.target_switches), one draw per pass that draws; the same plan again
    reuses them (no new compilation) and draws the same image, and a plan with other rows
    gets its own calls."""
    import mspp.gpu.executor as ex

    vol = _synthetic()
    r = make_renderer((40, 32))
    kw = dict(tf=SYN_TF, method=method, slices=24, light_size=16)
    if n is not None:
        kw["slices_per_pass"] = n
    plan = r.plan(vol, **kw)
    first = r.execute(plan)
    compiled = r.executor._compiled
    calls, _, prepared, _ = next(reversed(compiled.values()))
    fbos = {id(p.fbo.mglo) for p in prepared}
    draws = {id(p.vao.mglo) for p in prepared if p.vao is not None}
    functions = [c[0] for c in calls]  # each call (function, *arguments)
    binds = [c for c in functions if getattr(c, "__name__", "") == "use"]
    binds = [c for c in binds if id(c.__self__) in fbos]
    assert len(binds) == plan.target_switches
    rendered = [c for c in functions if getattr(c, "__self__", None) is not None]
    rendered = [c for c in rendered if id(c.__self__) in draws and c.__name__ == "render"]
    assert len(rendered) == plan.draw_calls
    count = len(compiled)
    made = []
    original = ex._Replay.compile

    def counting(self, *args):
        made.append(1)
        return original(self, *args)

    monkeypatch.setattr(ex._Replay, "compile", counting)
    again = r.execute(plan)
    assert not made and len(compiled) == count
    np.testing.assert_array_equal(again, first)
    r.execute(r.plan(vol, **{**kw, "slices": 20}))
    assert made


def _ran_during(barrier) -> bool:
    """Whether a thread waiting for Python's lock ran while ``barrier()`` was called: with
    the switch interval made long, the caller lets go of the lock only where a call does."""
    go, ran = threading.Event(), []
    t = threading.Thread(target=lambda: (go.wait(), ran.append(True)))
    t.start()
    go.set()
    until = time.perf_counter() + 0.01
    while time.perf_counter() < until:  # the thread woken meanwhile, waiting for the lock
        pass
    barrier()
    during = bool(ran)
    t.join()
    return during


def test_memory_barriers_let_go_of_pythons_lock(make_renderer):
    """Fused MSPP's passes meet memory barriers, where llvmpipe rasterises what was drawn
    (almost all of the frame's time): on an EGL context they are called without Python's
    lock (mspp.gpu.egl.barrier), so another thread runs meanwhile, where moderngl's keep it;
    the images are those of moderngl's barriers."""
    kw = dict(tf=SYN_TF, method="mspp-fused", slices=64, slices_per_pass=8)
    r = make_renderer((96, 96))
    assert r.executor.barrier is not None
    want = r.render(_synthetic(), **kw)
    ours, theirs = r.executor.barrier, r.ctx.memory_barrier
    met = {"ctypes": [], "moderngl": []}
    interval = sys.getswitchinterval()
    sys.setswitchinterval(100.0)
    try:
        for name, barrier in (("ctypes", ours), ("moderngl", theirs)):
            r.executor.barrier = lambda b=barrier, seen=met[name]: seen.append(_ran_during(b))
            image = r.render(_synthetic(), **kw)
            assert np.array_equal(image, want), name
    finally:
        sys.setswitchinterval(interval)
        r.executor.barrier = ours
    assert len(met["ctypes"]) == len(met["moderngl"]) >= 8  # a barrier after every group
    assert any(met["ctypes"]) and not any(met["moderngl"])


@pytest.mark.parametrize("kind", ["array", "3d"])
@pytest.mark.parametrize("dtype", ["f4", "f2"])
def test_layer_reader_reads_the_layers_asked_for(gl, kind, dtype):
    """egl.layer_reader: layers first..first+count-1 of a one-channel texture array or 3-D
    texture, as float32, what moderngl's whole read holds there."""
    gl.__enter__()
    read = egl.layer_reader()
    assert read is not None  # the tests' context is EGL's
    w, h, d = 5, 3, 6
    data = np.arange(w * h * d, dtype=np.float32).reshape(d, h, w) / 8.0  # exact in float16
    make = gl.texture_array if kind == "array" else gl.texture3d
    tex = make((w, h, d), 1, data.astype(np.float16 if dtype == "f2" else np.float32), dtype=dtype)
    try:
        for first, count in ((0, d), (2, 3), (5, 1)):
            got = read(tex, first, count)
            assert got.dtype == np.float32 and got.shape == (count, h, w)
            np.testing.assert_array_equal(got, data[first : first + count])
    finally:
        tex.release()
