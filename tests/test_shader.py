"""The shader composer and the frame's uniform block: includes expanded once, defines checked
both ways, constants and bindings emitted from Python, std140 packing read back by GLSL."""

from __future__ import annotations

import re

import moderngl
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mspp.errors import ShaderError
from mspp.frame import FRAME, IMAGES, SAMPLERS, SHADERS, Binding, ImageBinding, Shadow
from mspp.gpu.block import UniformBlock


def test_includes_and_defines_expanded():
    src = SHADERS.compose(
        "eye.frag",
        SHADOW=2,
        N_LIGHT=4,
        COMPOSITE=0,
        SHADING=1,
        TINT=1,
        OCCLUDERS=3,
        CLIP=1,
        PREINT=1,
        BRICKED=0,
        MASKED=0,
        SORT_LAST=0,
        CLIPPING=0,
        LV_POINT=0,
        LV_AT_PLANE=1,
    )
    assert src.startswith("#version 430 core\n")
    assert "#define N_LIGHT 4" in src and "#define SHADOW 2" in src
    assert "float sample_s(vec3 t)" in src  # from common.glsl
    assert src.count("float sample_s(vec3 t)") == 1
    assert "#include" not in src


LIGHT = dict(N_TARGETS=0, CLIP=0, PREINT=1, BRICKED=0, MASKED=0, SORT_LAST=0, CLIPPING=0)
"""Every define light.frag needs (half-angle's light pass in one process, pre-integrated)."""


def test_constants_and_block_come_from_python():
    src = SHADERS.compose("light.frag", **LIGHT)
    assert f"#define SHADOW_MULTI {int(Shadow.MULTI)}" in src
    assert f"#define BINDING_T {int(Binding.T)}" in src
    assert f"#define IMAGE_LAYERS {int(ImageBinding.LAYERS)}" in src
    assert FRAME.glsl() in src


def test_missing_define_fails_loudly():
    with pytest.raises(ShaderError, match="needs define"):
        SHADERS.compose("eye.frag", SHADOW=1, COMPOSITE=0, SHADING=0)


def test_unknown_define_fails_loudly():
    with pytest.raises(ShaderError, match="does not use define"):
        SHADERS.compose("light.frag", **LIGHT, N_LIHGT=3)


def test_define_may_not_shadow_a_constant():
    with pytest.raises(ShaderError, match="are constants"):
        SHADERS.compose("light.frag", **LIGHT, SHADOW_MULTI=5)


def test_missing_file():
    with pytest.raises(ShaderError, match="not found"):
        SHADERS.compose("nope.frag")


def _declared(src: str, kind: str) -> set[str]:
    return set(re.findall(rf"uniform\s+(?:writeonly\s+|readonly\s+)?{kind}\w*\s+(\w+)", src))


def test_sources_declare_only_block_members_samplers_and_images():
    """No shader source declares a loose uniform: every ``uniform`` line outside the generated
    block is a sampler or image with a fixed binding from the tables."""
    for name, text in SHADERS.sources().items():
        for line in text.splitlines():
            code = line.split("//")[0]
            if re.search(r"\buniform\b", code):
                m = re.search(
                    r"layout\(([^)]*)\)\s*uniform\s+(?:\w+\s+)?(sampler|image)\w*\s+(\w+)", code
                )
                assert m, f"{name}: loose uniform: {line.strip()}"
                binding = re.search(r"binding\s*=\s*(\w+)", m.group(1))
                assert binding, f"{name}: no fixed binding: {line.strip()}"
                table = SAMPLERS if m.group(2) == "sampler" else IMAGES
                assert m.group(3) in table, f"{name}: {m.group(3)} is not in the binding tables"
                prefix = "BINDING_" if m.group(2) == "sampler" else "IMAGE_"
                assert SHADERS.constants[binding.group(1)] == table[m.group(3)]
                assert binding.group(1).startswith(prefix)


def test_every_block_member_is_read_by_some_shader():
    """A value provided that no shader reads would be dead weight in the block."""
    text = "\n".join(SHADERS.sources().values())
    unused = [n for n in FRAME.names if not re.search(rf"\b{n}\b", text)]
    assert not unused


def test_block_layout_is_std140():
    b = UniformBlock(
        "B",
        0,
        [
            ("a", "vec3", ""),
            ("b", "float", ""),
            ("c", "vec2", ""),
            ("d", "mat4", ""),
            ("e", "int", ""),
        ],
    )
    offsets = {n: b.dtype.fields[n][1] for n in b.names}
    assert offsets == {"a": 0, "b": 12, "c": 16, "d": 32, "e": 96}
    assert b.size == 112
    with pytest.raises(ShaderError, match="no value for b"):
        b.pack({"a": (1, 2, 3), "c": (0, 0), "d": np.eye(4), "e": 1})
    with pytest.raises(ShaderError, match="zz not declared"):
        b.pack({"a": (1, 2, 3), "b": 0, "c": (0, 0), "d": np.eye(4), "e": 1, "zz": 0})


def test_glsl_reads_the_packed_block(gl):
    """Every member of the frame block, packed in Python with distinct values, read back by a
    shader (written into a buffer as floats): the std140 offsets agree with the driver's."""
    rng = np.random.default_rng(5)
    values, expected = {}, []
    for name, gtype, _ in FRAME.fields:
        shape = {"float": (), "int": (), "vec2": (2,), "vec3": (3,), "mat4": (4, 4)}.get(gtype)
        shape = {"double": (), "dvec2": (2,), "dvec3": (3,)}.get(gtype, shape)
        if gtype.startswith("vec4["):  # an array of vec4: element by element
            shape = (int(gtype[5:-1]), 4)
        v = rng.integers(-1000, 1000, shape) if gtype == "int" else rng.normal(size=shape)
        values[name] = v
        # what the shader writes: mat4 column by column (GL reads them column-major)
        expected.append(
            np.asarray(v, dtype=np.float64).T.ravel() if gtype == "mat4" else np.ravel(v)
        )
    expected = np.concatenate([np.asarray(e, dtype=np.float32) for e in expected])
    lines = []
    k = 0
    for name, gtype, _ in FRAME.fields:
        if gtype == "mat4":
            for col in range(4):
                for row in range(4):
                    lines.append(f"out_v[{k}] = {name}[{col}][{row}];")
                    k += 1
        elif gtype in ("float", "int", "double"):
            lines.append(f"out_v[{k}] = float({name});")
            k += 1
        elif gtype.startswith("vec4["):
            for i in range(int(gtype[5:-1])):
                for c in range(4):
                    lines.append(f"out_v[{k}] = {name}[{i}][{c}];")
                    k += 1
        else:
            for c in range(int(gtype[-1])):
                lines.append(f"out_v[{k}] = float({name}[{c}]);")
                k += 1
    src = (
        "#version 430\n" + FRAME.glsl() + "\nlayout(local_size_x = 1) in;\n"
        "layout(std430, binding = 1) buffer Out { float out_v[]; };\n"
        "void main() {\n" + "\n".join(lines) + "\n}\n"
    )
    prog = gl.compute_shader(src)
    ubo = gl.buffer(FRAME.pack(values))
    out = gl.buffer(reserve=4 * k)
    ubo.bind_to_uniform_block(FRAME.binding)
    out.bind_to_storage_buffer(1)
    prog.run(1)
    got = np.frombuffer(out.read(), dtype=np.float32)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    for obj in (prog, ubo, out):
        obj.release()


def _small_plan(method: str, camera: dict, size=(24, 16), light_size=16, **kwargs):
    """A planned frame of a small empty volume (and the volume), for the vertex-shader tests."""
    import mspp
    from mspp.gpu.specs import Capabilities
    from mspp.planner import plan_frame, volume_info

    data = np.zeros((12, 20, 16), dtype=np.float32)
    vol = mspp.Volume(data, spacing=(1.0, 1.0, 1.3))
    slices = kwargs.pop("slices", 33)
    settings = mspp.RenderSettings(
        method=method, slices=slices, slices_per_pass=4, light_size=light_size
    )
    plan = plan_frame(
        volume_info(vol),
        settings,
        size,
        Capabilities(),
        tf=mspp.TransferFunction.preset("grayscale"),
        camera=mspp.Camera(**camera),
        **kwargs,
    )
    return plan, vol


def _captured(gl, src: str, varying: str, plan, vertices: int, floats: int) -> np.ndarray:
    """``varying`` (``floats`` components) of the first ``vertices`` vertices of vertex shader
    ``src``, drawn without a vertex buffer with ``plan``'s frame block, by transform feedback."""
    prog = gl.program(vertex_shader=src, varyings=[varying])
    vao = gl.vertex_array(prog, [])
    ubo = gl.buffer(plan.uniforms)
    ubo.bind_to_uniform_block(FRAME.binding)
    out = gl.buffer(reserve=4 * floats * max(vertices, 1))
    fbo = gl.simple_framebuffer((1, 1))  # a complete framebuffer bound (nothing rasterised)
    fbo.use()
    vao.transform(out, vertices=vertices)
    gl.detect_framebuffer(0).use()  # not the one released below
    got = np.frombuffer(out.read(), dtype=np.float32).reshape(-1, floats)
    for obj in (vao, prog, ubo, out, fbo):
        obj.release()
    return got


@pytest.mark.parametrize(
    ("method", "camera"),
    [
        ("mspp", {}),
        ("half-angle", {"azimuth": 90.0, "elevation": 0.0}),  # planes through box corners
        ("view-aligned", {"azimuth": 45.0, "elevation": 0.0}),  # planes along z edges
    ],
)
def test_slice_vert_cuts_the_polygons_of_the_numpy_reference(gl, method, camera):
    """slice.vert with CUT, captured by transform feedback from a planned frame's block: the
    fans of the CPU's polygons, vertex for vertex and bit for bit (geometry.cut_fans, the
    stack's ``vertices``: the same triangles, so the rasteriser rounds as it did), on their
    planes, each slice's fan covering the area of the CPU's polygon."""
    from mspp.geometry import _polygons

    plan, vol = _small_plan(method, camera)
    st = plan.frame.stack
    assert st.cut and plan.vertices["slices"].records is None
    src = SHADERS.compose("slice.vert", SPACE=0, CUT=1)
    got = _captured(gl, src, "v_world", plan, int(st.first[-1]), 3)
    np.testing.assert_array_equal(got, st.vertices)
    tri = got.reshape(st.count, 4, 3, 3).astype(np.float64)
    area = 0.5 * np.linalg.norm(
        np.cross(tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 0, :]), axis=-1
    ).sum(axis=1)
    rows, counts = _polygons(st.normal, st.distances, vol.extents, st.bounds)
    start = np.cumsum(counts) - counts
    for k in range(st.count):
        p = rows[start[k] : start[k] + counts[k]]
        want = 0.0
        if len(p) >= 3:
            e = np.cross(p[1:-1] - p[0], p[2:] - p[0])
            want = 0.5 * float(np.linalg.norm(e.sum(axis=0)))
        assert abs(area[k] - want) < 1e-5, k
        assert np.allclose(got[12 * k : 12 * k + 12] @ st.normal, st.distances[k], atol=2e-6)


@pytest.mark.parametrize(
    ("camera", "light", "cut"),
    [
        ({}, None, True),
        ({"azimuth": 90.0, "elevation": 0.0}, None, False),  # planes through box corners
        ({"azimuth": 30.0, "elevation": 60.0}, (1.1, 1.3, -1.5), True),  # a point light
    ],
)
def test_rect_vert_covers_the_cpu_attenuation_rectangles(gl, camera, light, cut):
    """MSPP's attenuation rectangles made in rect.vert from the group's planes, captured by
    transform feedback: on texel boundaries, each holding the rectangle
    methods.common.light_regions finds on the CPU (from the planes' edge crossings) and at
    most a texel wider on a side; a group whose rectangle is empty there gets no area."""
    import mspp
    from mspp.methods.common import light_regions

    lit = mspp.PointLight(position=light, space="world") if light else None
    plan, _ = _small_plan("mspp", camera, slices=37, light=lit, gpu_cut=cut)
    f = plan.frame
    want = light_regions(f)
    groups = len(f.groups)
    got = _captured(gl, SHADERS.compose("rect.vert"), "gl_Position", plan, 6 * groups, 4)
    pos = got.reshape(groups, 6, 4)
    texel = (pos[..., :2].astype(np.float64) + 1) / 2 * f.light_size
    np.testing.assert_array_equal(texel, np.round(texel))  # on texel boundaries
    lo, hi = texel.min(axis=1), texel.max(axis=1)
    got = np.concatenate([lo, hi - lo], axis=1)
    for g in range(groups):
        x, y, w, h = want[g]
        if w == 0 or h == 0:
            assert got[g, 2] == 0 or got[g, 3] == 0, g
            continue
        assert lo[g, 0] <= x and lo[g, 1] <= y, g
        assert hi[g, 0] >= x + w and hi[g, 1] >= y + h, g
        assert np.all(lo[g] >= (x - 1, y - 1)) and np.all(hi[g] <= (x + w + 1, y + h + 1)), g


def _captured_covers(gl, plan, space: int, margin: float) -> list[np.ndarray]:
    """The triangles ``(T, 3, 2)`` float64 that slab.geom emits for each group of ``plan``
    (group.vert's triangle ``3g..3g+2`` in), captured by transform feedback."""
    from mspp.frame import SLAB_STRIP

    groups = len(plan.frame.groups)
    prog = gl.program(
        vertex_shader=SHADERS.compose("group.vert"),
        geometry_shader=SHADERS.compose("slab.geom", SPACE=space, MARGIN_TEXELS=margin),
        varyings=["gl_Position", "v_group"],
    )
    vao = gl.vertex_array(prog, [])
    ubo = gl.buffer(plan.uniforms)
    ubo.bind_to_uniform_block(FRAME.binding)
    record = np.dtype([("p", "<f4", 4), ("g", "<i4")])
    out = gl.buffer(reserve=record.itemsize * 3 * (SLAB_STRIP - 2) * groups)
    fbo = gl.simple_framebuffer((1, 1))  # a complete framebuffer bound (nothing rasterised)
    fbo.use()
    query = gl.query(primitives=True)
    with query:
        vao.transform(out, moderngl.TRIANGLES, vertices=3 * groups)
    gl.detect_framebuffer(0).use()  # not the one released below
    got = np.frombuffer(out.read(), dtype=record)[: 3 * query.primitives]
    for obj in (vao, prog, ubo, out, fbo):
        obj.release()
    tris = got["p"][:, :2].astype(np.float64).reshape(-1, 3, 2)
    owner = got["g"].reshape(-1, 3)
    assert np.all(owner == owner[:, :1])  # a triangle is one group's
    return [tris[owner[:, 0] == g] for g in range(groups)]


def _hull_area(points: np.ndarray) -> float:
    """Area of the convex hull of 2-D ``points`` (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        chain = []
        for p in seq:
            while len(chain) >= 2:
                (ax, ay), (bx, by) = chain[-2], chain[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                chain.pop()
            chain.append(p)
        return chain[:-1]

    ring = np.array(half(pts) + half(pts[::-1]))
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


_COUNT_FS = "#version 430 core\nout vec4 f;\nvoid main() { f = vec4(1.0); }\n"


def _coverage(gl, vao, ranges, size) -> np.ndarray:
    """How often each pixel of a ``size`` raster is drawn by each ``(first, count)`` vertex
    range of ``vao`` ``(G, h, w)``, counted by additive blending."""
    tex = gl.texture(size, 1, dtype="f4")
    fbo = gl.framebuffer([tex])
    out = []
    for first, count in ranges:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        gl.enable(moderngl.BLEND)
        gl.blend_func = moderngl.ONE, moderngl.ONE
        vao.render(moderngl.TRIANGLES, vertices=int(count), first=int(first))
        gl.disable(moderngl.BLEND)
        out.append(np.frombuffer(fbo.read(components=1, dtype="f4"), np.float32))
    gl.detect_framebuffer(0).use()
    fbo.release()
    tex.release()
    return np.array(out).reshape(len(out), size[1], size[0])


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    azimuth=st.floats(0.0, 360.0),
    elevation=st.floats(-80.0, 80.0),
    distance=st.floats(1.6, 4.0),
    light=st.one_of(
        st.none(),
        st.tuples(st.floats(-2.0, 2.0), st.floats(1.2, 2.0), st.floats(-2.0, 2.0)),
    ),
)
def test_slab_geom_covers_draw_each_pixel_once_holding_the_cpu_covers(
    gl, azimuth, elevation, distance, light
):
    """Rasterised, each group's cover from slab.geom (eye and light rasters) draws no pixel
    twice (the fused passes read and write each pixel once) and every pixel the CPU's cover of
    the same slab draws, in random views and lights."""
    import mspp

    lit = mspp.PointLight(position=light, space="world") if light else None
    cam = {"azimuth": azimuth, "elevation": elevation, "distance": distance}
    kw = dict(size=(192, 160), light_size=128, slices=37, light=lit)
    gpu, _ = _small_plan("mspp-fused", cam, gpu_cut=True, **kw)
    cpu, _ = _small_plan("mspp-fused", cam, gpu_cut=False, **kw)
    f = gpu.frame
    groups = len(f.groups)
    ubo = gl.buffer(gpu.uniforms)
    ubo.bind_to_uniform_block(FRAME.binding)
    vbo = gl.buffer(np.ascontiguousarray(cpu.vertices["covers"].records["p"]).tobytes())
    flat = gl.program(
        vertex_shader="#version 430 core\nin vec2 p;\n"
        "void main() { gl_Position = vec4(p, 0.0, 1.0); }\n",
        fragment_shader=_COUNT_FS,
    )
    flat_vao = gl.vertex_array(flat, [(vbo, "2f", "p")])
    rasters = ((0, 0, "fused-eye", f.size), (1, 2.5, "fused-light", (f.light_size,) * 2))
    for space, margin, kind, size in rasters:
        geom = gl.program(
            vertex_shader=SHADERS.compose("group.vert"),
            geometry_shader=SHADERS.compose("slab.geom", SPACE=space, MARGIN_TEXELS=margin),
            fragment_shader=_COUNT_FS,
        )
        geom_vao = gl.vertex_array(geom, [])
        got = _coverage(gl, geom_vao, [(3 * g, 3) for g in range(groups)], size)
        t = next(i for i, p in enumerate(cpu.passes) if p.kind == kind)
        rows = cpu.rows[cpu.rows["template"] == t]
        want = _coverage(gl, flat_vao, zip(rows["first"], rows["count"], strict=True), size)
        geom_vao.release()
        geom.release()
        assert got.max() <= 1.0, (kind, np.argwhere(got > 1)[:3].tolist())
        assert np.all(got >= want), (kind, np.argwhere(got < want)[:3].tolist())
    for obj in (flat_vao, flat, ubo, vbo):
        obj.release()


@pytest.mark.parametrize(
    ("camera", "light"),
    [
        ({}, None),
        ({"azimuth": 90.0, "elevation": 0.0}, None),  # planes through box corners
        ({"azimuth": 30.0, "elevation": 60.0}, (1.1, 1.3, -1.5)),  # a point light
        ({"distance": 1.2, "fov": 60.0}, None),  # slabs reaching behind the eye
    ],
)
def test_slab_geom_covers_the_cpu_covers_of_fused_mspp(gl, camera, light):
    """Fused MSPP's covers made in slab.geom, once per group (a plan cut on the GPU), captured
    by transform feedback: each group's strip holds the CPU's cover of the same slab
    (geometry.slab_hulls_seen, in a plan cut on the CPU), every CPU cover vertex inside one of
    its triangles, and is at most the eighth of a pixel (of the raster's coarser axis) larger
    that slab.geom grows it by beyond the CPU's growth: its area at most that of the CPU
    cover's Minkowski sum with a square of that half side. Its triangles, all of one orientation, do
    not overlap (their areas add up to the area of their vertices' convex hull), and they are
    a fan from the ring's lexicographically smallest vertex."""
    import mspp

    lit = mspp.PointLight(position=light, space="world") if light else None
    kw = dict(slices=37, light=lit)
    gpu, _ = _small_plan("mspp-fused", camera, gpu_cut=True, **kw)
    cpu, _ = _small_plan("mspp-fused", camera, gpu_cut=False, **kw)
    assert gpu.frame.stack.cut and "covers" not in gpu.vertices
    records = cpu.vertices["covers"].records
    for space, margin in ((0, 0), (1, 2.5)):
        covers = _captured_covers(gl, gpu, space, margin)
        kind = "fused-eye" if space == 0 else "fused-light"
        t = next(i for i, p in enumerate(cpu.passes) if p.kind == kind)
        rows = cpu.rows[cpu.rows["template"] == t]
        for g, tris in enumerate(covers):
            want = records["p"][rows["first"][g] : rows["first"][g] + rows["count"][g]]
            if not len(want):
                assert not len(tris), g
                continue
            e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
            area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
            assert np.all(area >= -1e-12), g  # one orientation
            hull_area = _hull_area(tris.reshape(-1, 2))
            assert area.sum() == pytest.approx(hull_area, rel=1e-6, abs=1e-12), g
            live = tris[area > 0]
            apex = np.array(min(map(tuple, tris.reshape(-1, 2))))
            assert np.all(np.any(np.all(live == apex, axis=2), axis=1)), g  # a fan from it
            w1, w2 = want[1::3] - want[::3], want[2::3] - want[::3]
            want_area = 0.5 * np.abs(w1[:, 0] * w2[:, 1] - w1[:, 1] * w2[:, 0]).sum()
            assert area.sum() >= want_area * (1 - 1e-6), g
            size = gpu.frame.size if space == 0 else (gpu.frame.light_size,) * 2
            r = 0.25 / min(size)  # an eighth of the coarser pixel, in NDC
            w, h = np.ptp(want.astype(np.float64), axis=0)
            assert area.sum() <= (want_area + 2 * r * (w + h) + 4 * r * r) * (1 + 1e-6), g
            # every CPU vertex inside (or on) one of the triangles
            rel = want[:, None, None, :].astype(np.float64) - tris[None]
            edge = np.roll(tris, -1, axis=1) - tris
            side = edge[None, ..., 0] * rel[..., 1] - edge[None, ..., 1] * rel[..., 0]
            inside = np.all(side >= -1e-7, axis=2) | (area[None] <= 0)
            assert np.all(np.any(inside & (area[None] > 0), axis=1)), g
