"""Frame plans without a GL context: the commands each method emits, in order, the slices each
group covers, the resources they declare, the frame constants, pickling."""

from __future__ import annotations

import dataclasses
import math
import pickle
import subprocess
import sys

import numpy as np
import pytest

import mspp
from mspp.errors import InputError
from mspp.frame import FRAME
from mspp.gpu.specs import Capabilities
from mspp.methods import METHODS
from mspp.planner import plan_frame, volume_info

CAPS = Capabilities()  # no context: the GL 4.3 minimums, 8 colour attachments


def _volume() -> mspp.Volume:
    z, y, x = np.mgrid[0:20, 0:24, 0:28].astype(np.float32)
    return mspp.Volume(np.exp(-((x - 14) ** 2 + (y - 12) ** 2 + (z - 10) ** 2) / 60.0))


VOLUME = _volume()
INFO = volume_info(VOLUME)
TF = mspp.TransferFunction.preset("grayscale")


def plan(method="mspp", slices=10, n=4, shadows=True, size=(32, 24), **kw) -> mspp.FramePlan:
    keys = ("camera", "light", "illumination", "surfaces", "gpu_cut", "reuse")
    scene = {k: kw.pop(k) for k in keys if k in kw}
    settings = mspp.RenderSettings(
        method=method, slices=slices, slices_per_pass=n, shadows=shadows, light_size=32, **kw
    )
    return plan_frame(INFO, settings, size, CAPS, tf=TF, **scene)


def kinds(p) -> list[str]:
    return [c.kind for c in p.commands]


def test_half_angle_is_eye_and_light_per_slice():
    p = plan("half-angle", slices=7)
    assert kinds(p) == ["clear", "clear"] + ["eye", "light"] * 7 + ["resolve"]
    eye = [c for c in p.commands if c.kind == "eye"]
    assert [(c.start, c.stop) for c in eye] == [(k, k + 1) for k in range(7)]
    light = [c for c in p.commands if c.kind == "light"]
    assert {c.target for c in light} == {"light.A0"} and p.light_result == "light.A0"
    # each slice draws its own triangles: the stack's vertex ranges
    st = p.frame.stack
    assert [(c.first, c.count) for c in eye] == [st.vertex_range(k, k + 1) for k in range(7)]
    assert (p.pass_count, p.draw_calls, p.target_switches) == (2 * 7 + 1,) * 3


@pytest.mark.parametrize("slices,n", [(10, 4), (8, 8), (9, 1), (13, 5)])
def test_mspp_groups_have_three_passes(slices, n):
    p = plan("mspp", slices=slices, n=n)
    groups = math.ceil(slices / n)
    assert kinds(p) == ["clear", "clear"] + ["light-mrt", "eye", "attenuation"] * groups + [
        "resolve"
    ]
    spans = [(c.start, c.stop) for c in p.commands if c.kind == "light-mrt"]
    assert spans == [(s, min(s + n, slices)) for s in range(0, slices, n)]
    assert spans == [(c.start, c.stop) for c in p.commands if c.kind == "eye"]
    assert p.pass_count == 3 * groups + 1
    assert p.textures["light.L0"].size == (32, 32)
    assert p.framebuffers["light.mrt"].color == tuple(f"light.L{j}" for j in range(n))
    u = FRAME.unpack(p.uniforms)
    assert u["u_slice_count"] == slices and u["u_group_size"] == n


def test_mspp_unshadowed_is_one_eye_pass_per_group():
    p = plan("mspp", slices=40, n=16, shadows=False)
    assert kinds(p) == ["clear"] + ["eye"] * 3 + ["resolve"]
    assert not any(r.startswith("light.") for r in p.textures)
    assert p.light_result is None


@pytest.mark.parametrize("gpu_cut", [False, True])
def test_fused_is_two_passes_per_group_with_layers(gpu_cut):
    p = plan("mspp-fused", slices=50, n=16, gpu_cut=gpu_cut)
    assert kinds(p) == ["clear", "clear"] + ["fused-light", "fused-eye"] * 4 + ["resolve"]
    assert p.textures["light.layers"].layers == 16
    eye = [c for c in p.commands if c.kind == "fused-eye"]
    assert [(c.start, c.stop) for c in eye] == [(0, 16), (16, 32), (32, 48), (48, 50)]
    if gpu_cut:  # slab.geom makes group g's cover from triangle g, vertices 3g..3g+2
        assert "covers" not in p.vertices and p.frame.stack.cut
        for g, c in enumerate(c for c in p.commands if c.kind.startswith("fused")):
            assert (c.first, c.count) == (3 * (g // 2), 3)
        for t in p.passes:
            if t.kind.startswith("fused"):
                assert (t.program.vert, t.program.geom) == ("group.vert", "slab.geom")
        return
    # the covers carry their group's number: the shader derives its planes from it
    covers = p.vertices["covers"].records
    for g, c in enumerate(eye):
        assert c.count > 0 and set(covers["g"][c.first : c.first + c.count]) == {g}


def test_view_aligned_is_one_draw():
    p = plan("view-aligned", slices=30)
    assert kinds(p) == ["clear", "eye", "resolve"]
    c = p.commands[1]
    assert (c.start, c.stop, c.first, c.count) == (0, 30, 0, len(p.frame.stack.vertices))


def test_translucency_alternates_the_light_buffers():
    illum = mspp.Illumination(translucency=0.5)
    p = plan("half-angle", slices=4, illumination=illum)
    cmds = [c for c in p.commands if c.kind in ("eye", "blur", "light")]
    assert [c.kind for c in cmds] == ["eye", "blur", "light"] * 4
    blur_targets = [c.target for c in cmds if c.kind == "blur"]
    assert blur_targets == ["light.A1", "light.A0", "light.A1", "light.A0"]
    light_targets = [c.target for c in cmds if c.kind == "light"]
    assert light_targets == blur_targets and p.light_result == "light.A0"
    # the blur pass reads the current buffer
    blurs = [q for q in p.passes if q.kind == "blur"]
    assert {(q.target, dict(q.textures)[2]) for q in blurs} == {
        ("light.A1", "light.A0"),
        ("light.A0", "light.A1"),
    }
    m = plan("mspp", slices=12, n=4, illumination=illum)
    att = [c.target for c in m.commands if c.kind == "attenuation"]
    assert att == ["light.A1", "light.A0", "light.A1"] and m.light_result == "light.A1"


def test_surfaces_add_caster_geometry_and_surface_passes():
    cam = mspp.Camera()
    box = mspp.Mesh.box((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1))
    surfaces = mspp.mesh.scene_surfaces([box], mspp.Ground(), cam, INFO.extents)
    p = plan("mspp", slices=12, n=4, camera=cam, surfaces=surfaces)
    k = kinds(p)
    assert k[:5] == ["clear", "caster", "clear", "geometry", "clear"]
    assert k.count("surface") <= 3 and k[-1] == "resolve"
    eye = next(q for q in p.passes if q.kind == "eye")
    assert eye.target == "eye+depth" and eye.depth
    assert p.framebuffers["eye+depth"].depth_mask is False
    unshadowed = plan("mspp", slices=12, n=4, camera=cam, surfaces=surfaces, shadows=False)
    assert "caster" not in kinds(unshadowed) and "surface" not in kinds(unshadowed)


def test_every_pass_reads_and_writes_declared_resources():
    for name, m in METHODS.items():
        for shadows in (True, False):
            p = plan(name, n=m.default_slices_per_pass, shadows=shadows)
            for q in p.passes:
                assert q.target in p.framebuffers
                for _, role in q.textures:
                    assert role in p.textures, (name, q.kind, role)
                for _, role, _ in q.images:
                    assert role in p.textures
            for spec in p.framebuffers.values():
                assert set(spec.color) <= set(p.textures)


def test_methods_agree_on_the_slices():
    """Half-angle, MSPP and fused MSPP plan the same stack: the same samples (§5)."""
    stacks = [plan(m, n=4).frame.stack for m in ("half-angle", "mspp", "mspp-fused")]
    for st in stacks[1:]:
        np.testing.assert_array_equal(st.distances, stacks[0].distances)
        np.testing.assert_array_equal(st.normal, stacks[0].normal)


def test_capabilities_bound_slices_per_pass():
    settings = mspp.RenderSettings(method="mspp", slices=16, slices_per_pass=6)
    plan_frame(INFO, settings, (8, 8), Capabilities(max_color_attachments=6), tf=TF)
    with pytest.raises(InputError, match=r"1\.\.4 slices per pass"):
        plan_frame(INFO, settings, (8, 8), Capabilities(max_color_attachments=4), tf=TF)


def test_plan_pickles():
    p = plan("mspp-fused", slices=20, n=8)
    q = pickle.loads(pickle.dumps(p))
    assert q.uniforms == p.uniforms and q.passes == p.passes
    np.testing.assert_array_equal(q.rows, p.rows)
    assert q.describe() == p.describe()


def test_frame_constants():
    cam = mspp.Camera(azimuth=10, elevation=5, projection="orthographic")
    p = plan("half-angle", slices=9, camera=cam)
    u = FRAME.unpack(p.uniforms)
    st = p.frame.stack
    np.testing.assert_allclose(u["u_d0"], st.distances[0], rtol=1e-6)
    np.testing.assert_allclose(u["u_d0"] + 8 * u["u_d_step"], st.distances[-1], rtol=1e-5)
    np.testing.assert_allclose(u["u_h"], st.normal, rtol=1e-6)
    np.testing.assert_allclose(u["u_eye_vp"], p.frame.eye_vp, rtol=1e-6)
    np.testing.assert_allclose(u["u_inv_eye_vp"] @ p.frame.eye_vp, np.eye(4), atol=1e-5)
    assert u["u_orthographic"] == 1 and u["u_group_size"] == 1


def test_planning_loads_no_gl():
    """A plan is made without any GL context: no context backend is even loaded."""
    code = (
        "import sys, numpy as np, mspp\n"
        "from mspp.planner import plan_frame, volume_info\n"
        "from mspp.gpu.specs import Capabilities\n"
        "v = mspp.Volume(np.ones((4, 5, 6), np.float32))\n"
        "for m in mspp.METHODS:\n"
        "    plan_frame(volume_info(v), mspp.RenderSettings(method=m, slices=8), (8, 8),\n"
        "               Capabilities(), tf=mspp.TransferFunction.preset('grayscale'))\n"
        "assert 'glcontext' not in sys.modules, 'a GL context backend was loaded'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_fused_cuts_only_the_polygons_its_covers_need():
    """Fused MSPP draws no slice polygons: with its covers made on the CPU its stack has those
    of each group's first and last plane (cut on the CPU), the polygons the vertex shader cuts
    for MSPP's stack of the same planes, and none of the others; the covers are the same.
    With its covers made on the GPU (slab.geom) it cuts none."""
    assert plan("mspp-fused", slices=40, n=16).frame.stack.cut
    fused = plan("mspp-fused", slices=40, n=16, gpu_cut=False)
    st = fused.frame.stack
    full = plan("mspp", slices=40, n=8).frame.stack  # the same planes, cut in slice.vert
    assert not st.cut and full.cut
    np.testing.assert_array_equal(st.distances, full.distances)
    ends = {0, 15, 16, 31, 32, 39}
    for k in range(40):
        a, c = st.vertex_range(k, k + 1)
        if k in ends:
            b, d = full.vertex_range(k, k + 1)
            assert c > 0 and d == 12
            # the same polygon: each vertex of one lies on a vertex of the other
            mine, theirs = st.vertices[a : a + c], full.vertices[b : b + d]
            gap = np.linalg.norm(mine[:, None] - theirs[None], axis=-1)
            assert gap.min(axis=1).max() < 1e-6 and gap.min(axis=0).max() < 1e-6
        else:
            assert c == 0
    from mspp.geometry import slab_hulls

    groups = fused.frame.groups.tolist()
    got = slab_hulls(st, groups, fused.frame.extent, fused.frame.eye_vp)
    want = slab_hulls(full, groups, fused.frame.extent, fused.frame.eye_vp)
    np.testing.assert_array_equal(got[0], want[0])
    assert got[1] == want[1]


@pytest.mark.parametrize("method", ["half-angle", "mspp", "view-aligned"])
def test_slice_polygons_are_cut_in_the_vertex_shader(method):
    """The slice methods' plans carry no slice geometry: the passes draw 12 vertices a slice
    from gl_VertexID, and the frame block holds the box slice.vert cuts them from."""
    p = plan(method, slices=20)
    st = p.frame.stack
    assert st.cut and p.vertices["slices"].records is None
    assert p.vertices["slices"].attributes == ()
    values = FRAME.unpack(p.uniforms)
    np.testing.assert_allclose(values["u_cut_lo"], st.bounds[0], rtol=1e-6)
    np.testing.assert_allclose(values["u_cut_hi"], st.bounds[1], rtol=1e-6)
    assert st.margin > 0 and np.all(st.bounds[1] > 0.5 * p.frame.extent)
    slice_cmds = [
        c for c in p.commands if c.program is not None and "slice.vert" in str(c.program.vert)
    ]
    assert slice_cmds and all(c.first == 12 * c.start for c in slice_cmds)
    assert all(c.count == 12 * (c.stop - c.start) for c in slice_cmds)


@pytest.mark.parametrize("point", [False, True])
def test_light_rectangles_from_edge_crossings_are_those_of_the_polygons(point):
    """MSPP's attenuation rectangles from the planes' edge crossings (geometry.crossing_bounds)
    are those of the polygons' vertices (the path a bricked frame takes), on several views."""
    from dataclasses import replace

    from mspp.methods.common import light_regions

    light = mspp.PointLight(position=(1.2, 1.4, 1.6), space="world") if point else None
    for az in range(0, 360, 45):
        cam = mspp.Camera(azimuth=az, elevation=30 - az / 8)
        for cut in (True, False):
            f = plan("mspp", slices=48, n=4, camera=cam, light=light, gpu_cut=cut).frame
            want = light_regions(replace(f, bricked=True))  # from st.vertices
            np.testing.assert_array_equal(light_regions(f), want)
            assert (want[:, 2:] > 0).any()


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"shadows": False},
        {"precision": "float16", "transparent": True},
        {"preintegrate": False, "gpu_cut": False},
        {"illumination": mspp.Illumination(translucency=0.5, shadow_tint=(1.0, 0.6, 0.3))},
        {"light": mspp.PointLight(position=(1.2, 1.4, 1.6), space="world")},
        {"crop": (0.1, 0.9, 0.0, 0.8, 0.2, 1.0), "early_termination": 0.9},
    ],
)
@pytest.mark.parametrize("method", sorted(METHODS))
def test_plans_reusing_the_passes_of_other_views_are_the_same(method, kw):
    """plan_frame takes a frame's passes from a recent frame with the same emission_key (an
    orbit's next view): every field of every plan, pickled, is byte for byte that of the plan
    made without reuse (a whole plan's pickle shares its objects differently), over
    views where the compositing order flips, for every method and setting."""
    from mspp.planner import EMISSIONS, emission_key

    n = {"mspp": 4, "mspp-fused": 8}.get(method, 1)
    EMISSIONS.clear()
    views = [(0, 20), (35, 20), (170, -40), (250, 70), (35, 20)]
    for azimuth, elevation in views:
        cam = mspp.Camera(azimuth=azimuth, elevation=elevation)
        a = plan(method, slices=21, n=n, camera=cam, **kw)
        b = plan(method, slices=21, n=n, camera=cam, reuse=False, **kw)
        for field in dataclasses.fields(a):
            got, want = (pickle.dumps(getattr(p, field.name)) for p in (a, b))
            assert got == want, (azimuth, elevation, field.name)
    if kw.get("gpu_cut", True):  # reused: fewer recorded than views (at most one per order)
        assert emission_key(a.frame) is not None and len(EMISSIONS) <= 2


def test_plan_counts_are_the_properties_and_follow_the_commands():
    """FramePlan.counts() (remembered per command list and templates) gives what the three
    properties compute, for the first plan of a setting, its next views (a hit), a plan that
    reuses nothing, and another setting (other rows: counted again)."""
    from mspp.plan import _COUNTS

    _COUNTS.clear()
    seen = []
    for method, n, slices in [
        ("mspp", 4, 21),
        ("mspp", 4, 21),
        ("mspp", 4, 13),
        ("half-angle", 1, 9),
    ]:
        for azimuth in (0, 35, 170):
            for reuse in (True, False):
                p = plan(
                    method, slices=slices, n=n, camera=mspp.Camera(azimuth=azimuth), reuse=reuse
                )
                want = (p.pass_count, p.draw_calls, p.target_switches)
                assert p.counts() == want == p.counts()
                seen.append(want)
    assert len(set(seen)) >= 2  # the settings differ in what they count
    assert 0 < len(_COUNTS) <= 16
    # a plan whose rows change after a count is counted again (the rows are the key)
    p = plan("half-angle", slices=7)
    before = p.counts()
    p.rows = p.rows[:-1].copy()
    assert p.counts() == (p.pass_count, p.draw_calls, p.target_switches) != before


def test_recent_keeps_the_most_recently_used():
    """mspp.recent.Recent, the caches' one mechanism: a get makes its key the most recent,
    a put beyond the size drops the least recently used, a miss gives the default."""
    from mspp.recent import Recent

    r = Recent(2)
    r.put("a", 1)
    r.put("b", 2)
    assert r.get("a") == 1  # "b" is now the oldest
    r.put("c", 3)
    assert r.get("b", "gone") == "gone" and len(r) == 2
    assert list(r.values()) == [1, 3]
    r.put("a", 4)  # a put of a held key replaces it and makes it the most recent
    assert list(r.values()) == [3, 4]
    r.clear()
    assert len(r) == 0 and r.get("a") is None


@pytest.mark.parametrize("method", ["half-angle", "mspp", "mspp-fused", "view-aligned"])
def test_frame_switches_are_defines(method):
    """What a frame keeps fixed is compiled in: MASKED where the volume has a validity channel
    (NaN voxels), CLIPPING where a crop or clip planes cut it; every program that samples the
    volume says so, and the frame block has no u_masked."""

    def defines(p) -> list[dict]:
        progs = {c.program for c in p.commands if c.program is not None}
        return [dict(g.defines) for g in progs if "MASKED" in dict(g.defines)]

    assert "u_masked" not in {name for name, *_ in FRAME.fields}
    plain = defines(plan(method))
    assert plain and all(d["MASKED"] == 0 for d in plain)
    assert all(d["CLIPPING"] == 0 for d in plain if "CLIPPING" in d)
    a = np.array(VOLUME.data)
    a[5, 5, 5] = np.nan
    masked = plan_frame(
        volume_info(mspp.Volume(a)),
        mspp.RenderSettings(method=method, slices=10),
        (32, 24),
        CAPS,
        tf=TF,
    )
    assert all(d["MASKED"] == 1 for d in defines(masked))
    for kw in ({"crop": (0.1, 0.9, 0.0, 1.0, 0.0, 1.0)}, {"clip_planes": ((1.0, 0.0, 0.0, 0.1),)}):
        clipped = [d for d in defines(plan(method, **kw)) if "CLIPPING" in d]
        assert clipped and all(d["CLIPPING"] == 1 for d in clipped), kw
