"""Sort-last rendering on MPI (ALGORITHMS.md §10, mspp.mpi): 2 and 4 ranks (started here under
MPICH's ``mpiexec``, oversubscribed on llvmpipe) give the single-process image within 2/255
for half-angle, MSPP and fused MSPP, an occluder in the first ranks' bricks shadowing a
receiver in the last ranks', and with the light volume built across the ranks; the traffic is
what the plan says; the CLI's ``--mpi`` writes the
serial image; ``--mpi`` without a launcher, and more ranks than bricks along the cut axis, are
one error line each."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mspp.bricks import BrickLayout
from mspp.cli import main
from mspp.errors import InputError
from mspp.mpi import (
    LAUNCHER_VARIABLES,
    Share,
    composite_front_to_back,
    sync_points,
    visibility_order,
)
from mspp.scene import Camera

sys.path.insert(0, str(Path(__file__).parent))
import mpi_case

CASE = Path(__file__).with_name("mpi_case.py")
BIN = Path(sys.executable).parent
METHODS = ["half-angle", "mspp", "mspp-fused"]
LIGHT_VOLUME = ["mspp-fused+lv", "half-angle+lv"]  # the light volume read by fused MSPP, half-angle


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in LAUNCHER_VARIABLES}
    # local processes only (no ssh), whichever MPI's mpiexec this is: MPICH's Hydra reads
    # HYDRA_LAUNCHER; Open MPI wants its root and oversubscription permissions
    env.update(
        HYDRA_LAUNCHER="fork",
        OMPI_ALLOW_RUN_AS_ROOT="1",
        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
        OMPI_MCA_rmaps_base_oversubscribe="1",
        LP_NUM_THREADS="1",  # several llvmpipe processes on few cores
    )
    return env


def mpiexec(ranks: int, *args, timeout: float = 240) -> subprocess.CompletedProcess:
    pytest.importorskip("mpi4py")
    exe = BIN / "mpiexec"
    if not exe.exists():
        pytest.skip("no mpiexec beside this Python (pip install 'mspp[mpi]')")
    cmd = [str(exe), "-n", str(ranks), *map(str, args)]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=timeout, env=_env(), cwd=BIN.parent
    )


# -- NumPy only --------------------------------------------------------------------------------


def test_share_cuts_the_longest_axis_into_whole_bricks():
    layout = BrickLayout((40, 64, 24), (8, 8, 8))  # 5 x 8 x 3 bricks: cut along y
    assert Share.axis(layout) == 1
    runs = [Share(r, 3).bricks(layout) for r in range(3)]
    assert runs == [(0, 3), (3, 6), (6, 8)]
    spans = [Share(r, 3).interval(layout) for r in range(3)]
    assert spans[0][0] == 0.0 and spans[-1][1] == 1.0
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))
    own = [Share(r, 3).frame_values(layout) for r in range(3)]
    assert own[0]["u_own"] == (-1e30, 3 / 8) and own[2]["u_own"] == (6 / 8, 1e30)
    assert {o["u_own_axis"] for o in own} == {1}
    # resident: the slab and the bricks within reach (2 voxels: one brick each side)
    res = Share(1, 3).resident(layout, np.arange(layout.count), 2.0)
    ys = {layout.index(int(i))[1] for i in res}
    assert ys == set(range(2, 7))


def test_share_refuses_a_rank_without_a_brick():
    layout = BrickLayout((32, 32, 32), (16, 16, 16))
    with pytest.raises(InputError, match="3 MPI ranks, but the volume has 2 bricks"):
        Share(0, 3).bricks(layout)


def test_visibility_order():
    spans = [(0.0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 1.0)]
    ext = np.ones(3)
    # orthographic along -x (azimuth 90: the eye on +x looks towards -x): from the top slab
    cam = Camera(azimuth=90.0, elevation=0.0, projection="orthographic")
    order = visibility_order(spans, 0, cam, ext)
    expect = [3, 2, 1, 0] if cam.view_direction()[0] < 0 else [0, 1, 2, 3]
    assert order == expect
    # perspective with the eye inside slab 1 (x = -0.2): slab 1 first, each side outwards
    eye = Camera(target=(-0.2, 0.0, 0.0), distance=0.05, azimuth=0.0, elevation=89.0)
    order = visibility_order(spans, 0, eye, ext)
    assert order[0] == 1
    assert order.index(2) < order.index(3)


def test_composite_front_to_back():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1, (3, 4, 5, 4)).astype(np.float32)
    a[..., :3] *= a[..., 3:]  # premultiplied
    out = composite_front_to_back(a, [2, 0, 1])
    ref = a[2].copy()
    for k in (0, 1):
        ref = ref + (1 - ref[..., 3:]) * a[k]
    np.testing.assert_allclose(out, ref, rtol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_sync_points(make_renderer, method):
    """One reduction per group, after its light pass, and the composite before the resolve."""
    r = make_renderer(mpi_case.SIZE)
    plan = r.plan(mpi_case.scene(), method=method, **mpi_case.KW)
    points = [(i, a[0]) for i, acts in sync_points(plan).items() for a in acts]
    kinds = [c.kind for c in plan.commands]
    assert [i for i, a in points if a == "composite"] == [kinds.index("resolve")]
    assert points[-1][1] == "composite"  # after the last group's reduction
    light = {"half-angle": "light", "mspp": "light-mrt", "mspp-fused": "fused-light"}[method]
    assert [i for i, a in points if a != "composite"] == [
        i + 1 for i, k in enumerate(kinds) if k == light
    ]
    assert len(points) - 1 == len(plan.frame.groups)


def test_sync_points_of_a_light_volume_build(make_renderer):
    """A frame reading the light volume reduces nothing of its own (the composite only); its
    build reduces after each pass the layers of the group's planes and A."""
    from mspp.lightvolume import ROLE

    r = make_renderer(mpi_case.SIZE)
    plan = r.plan(mpi_case.scene(), method="mspp-fused", light_volume=True, **mpi_case.KW)
    assert [a for acts in sync_points(plan).values() for a in acts] == [("composite", "eye")]
    ((_, build),) = plan.derived.values()
    points = sync_points(build)
    kinds = [c.kind for c in build.commands]
    assert sorted(points) == [i + 1 for i, k in enumerate(kinds) if k == "light-volume"]
    actions = [a for i in sorted(points) for a in points[i]]
    groups = build.frame.groups
    assert len(groups) > 1 and groups[-1, 1] == build.textures[ROLE].size[2]
    assert [a[:2] for a in actions] == [("fused", ROLE)] * len(groups)
    assert [(a[2], a[3]) for a in actions] == [(int(a), int(b - a)) for a, b in groups]


def test_single_process_plan_unchanged(make_renderer):
    """A frame not under MPI: the executor gets no hook, the frame block owns every sample."""
    r = make_renderer(mpi_case.SIZE)
    assert r.share is None and r.frame_hook is None
    plan = r.plan(mpi_case.scene(), method="mspp", **mpi_case.KW)
    assert plan.bricks is None


# -- the CLI without a launcher ----------------------------------------------------------------


def test_mpi_flag_without_launcher(tmp_path, capsys, monkeypatch):
    for v in LAUNCHER_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    src = tmp_path / "v.npy"
    np.save(src, np.zeros((8, 8, 8), np.float32))
    out = tmp_path / "out.png"
    assert main(["render", str(src), "-o", str(out), "--mpi"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("mspp: error: --mpi needs an MPI launcher: run mpiexec -n N")
    assert not out.exists()


# -- under mpiexec -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def serial(ctx):
    from mspp import Renderer

    with Renderer(size=mpi_case.SIZE, ctx=ctx) as r:
        cases = {m: mpi_case.case(m)[0] for m in METHODS + LIGHT_VOLUME}
        images = {m: r.render(mpi_case.scene(), **kw, **mpi_case.KW) for m, kw in cases.items()}
        unlit = r.render(mpi_case.scene(), method="half-angle", shadows=False, **mpi_case.KW)
        plans = {m: r.plan(mpi_case.scene(), **kw, **mpi_case.KW) for m, kw in cases.items()}
    return images, unlit, plans


@pytest.mark.parametrize("ranks", [2, 4])
def test_sort_last_equals_single_process(tmp_path, serial, ranks):
    images, unlit, plans = serial
    # the receiver (rank R-1's slab) is in the occluder's (rank 0's) shadow: a darkening the
    # sort-last frame must reproduce
    assert np.abs(images["half-angle"].astype(int) - unlit).max() > 60
    out = tmp_path / "mpi.npz"
    run = mpiexec(ranks, sys.executable, CASE, out, *METHODS, *LIGHT_VOLUME)
    assert run.returncode == 0, run.stderr[-3000:]
    got = np.load(out)
    for m in METHODS:
        diff = int(np.abs(got[m].astype(int) - images[m]).max())
        assert diff <= 2, (ranks, m, diff)
        # traffic: one allreduce per group of its layers (fused MSPP: and A), one eye partial
        f = plans[m].frame
        texels = f.light_size**2
        counts = f.groups[:, 1] - f.groups[:, 0]
        layers = {"half-angle": counts, "mspp": counts, "mspp-fused": counts + 1}[m]
        w, h = f.size
        expect = (len(f.groups), 4 * texels * int(layers.sum()), 16 * w * h, 0)
        assert tuple(got[f"{m}.traffic"]) == expect, m
    for m in LIGHT_VOLUME:
        # the light volume, built on the ranks, shadows the receiver as in one process
        assert np.abs(images[m].astype(int) - unlit).max() > 60, m
        for name in (m, f"{m}.again"):
            diff = int(np.abs(got[name].astype(int) - images[m]).max())
            assert diff <= 2, (ranks, name, diff)
        # the first frame reduces each group of the build's planes and A; the second
        # reuses the light volume: no reduction, the eye partial only
        ((_, build),) = plans[m].derived.values()
        f = build.frame
        layers = int((f.groups[:, 1] - f.groups[:, 0] + 1).sum())
        w, h = plans[m].frame.size
        expect = (len(f.groups), 4 * f.light_size**2 * layers, 16 * w * h, 1)
        assert tuple(got[f"{m}.traffic"]) == expect, m
        assert tuple(got[f"{m}.again.traffic"]) == (0, 0, 16 * w * h, 0), m


def _mpi_against_serial(tmp_path, gl, src, flags, *more):
    """``mspp render SRC FLAGS`` in this process and on 2 ranks with ``--mpi MORE``: the two
    images within 2/255. Returns the run, the MPI image's path and the serial image."""
    from PIL import Image

    ref = tmp_path / "serial.png"
    assert main(["render", str(src), "-o", str(ref), *flags]) == 0
    gl.__enter__()
    out = tmp_path / "mpi.png"
    run = mpiexec(2, BIN / "mspp", "render", src, "-o", out, *flags, "--mpi", *more)
    assert run.returncode == 0, run.stderr[-3000:]
    a = np.asarray(Image.open(out)).astype(int)
    b = np.asarray(Image.open(ref)).astype(int)
    assert a.shape == b.shape and np.abs(a - b).max() <= 2
    return run, out, b


def test_cli_mpi_render(tmp_path, gl):
    """The scene turned to lie along z, 16 x 16 x 32 voxels: cut along z, the light along +z.
    (The in-process CLI makes and releases its own contexts: the tests' is made current
    again.)"""
    src = tmp_path / "v.npy"
    a = mpi_case.scene().data.transpose(2, 1, 0)[:, 8:24, 8:24]  # [z][y][x]
    np.save(src, np.ascontiguousarray(a))
    flags = ["--size", "48x48", "--window", "0,1", "--azimuth", "30", "--elevation", "20"]
    flags += ["--light-dir", "0.1,0.2,1", "--light-space", "world", "--method", "mspp"]
    run, out, b = _mpi_against_serial(tmp_path, gl, src, flags, "--stats")
    assert run.stdout.count(f"wrote {out}") == 1
    assert "time in allreduce" in run.stdout and "allreduces per frame" in run.stdout
    unlit = tmp_path / "unlit.png"
    assert main(["render", str(src), "-o", str(unlit), *flags, "--no-shadows"]) == 0
    gl.__enter__()
    from PIL import Image

    assert np.abs(np.asarray(Image.open(unlit)).astype(int) - b).max() > 60  # a shadow


def test_cli_mpi_more_ranks_than_bricks(tmp_path):
    src = tmp_path / "v.npy"
    np.save(src, mpi_case.scene().data)
    out = tmp_path / "mpi.png"
    run = mpiexec(3, BIN / "mspp", "render", src, "-o", out, "--brick-size", "16", "--mpi")
    assert run.returncode == 2, (run.stdout, run.stderr)
    err = [line for line in run.stderr.splitlines() if line.startswith("mspp: error:")]
    assert len(err) == 1, run.stderr
    assert "3 MPI ranks, but the volume has 2 bricks" in err[0]
    assert "Traceback" not in run.stderr
    assert not out.exists()


def test_cli_mpi_light_volume(tmp_path, gl):
    """``--light-volume --mpi`` on 2 ranks writes the serial light-volume image (the light fixed
    in the world, as an orbit keeps it); ``--stats``' warm frame reuses the light volume."""
    src = tmp_path / "v.npy"
    np.save(src, mpi_case.scene().data)
    flags = ["--size", "48x48", "--window", "0,1", "--azimuth", "30", "--elevation", "20"]
    flags += ["--light-dir", "1,0.2,0.1", "--light-space", "world", "--light-volume"]
    run, out, _ = _mpi_against_serial(tmp_path, gl, src, flags, "--stats")
    assert run.stdout.count(f"wrote {out}") == 1
    # --stats describes a warm frame: the light volume kept from the first, nothing reduced
    assert [line for line in run.stdout.splitlines() if "light volume" in line and "reused" in line]
    assert [
        line for line in run.stdout.splitlines() if "allreduces per frame" in line and " 0 " in line
    ]


def test_cli_mpi_warning_said_once(tmp_path):
    """A warning every rank meets (here: a point light too far away, lit as a directional one)
    is one line, rank 0's, and the render goes on."""
    src = tmp_path / "v.npy"
    np.save(src, mpi_case.scene().data)
    out = tmp_path / "mpi.png"
    far = ["--light-pos", "1e7,0,0", "--size", "24x24", "--slices", "16"]
    run = mpiexec(2, BIN / "mspp", "render", src, "-o", out, *far, "--mpi")
    assert run.returncode == 0, (run.stdout, run.stderr)
    said = [line for line in run.stderr.splitlines() if "mspp: warning:" in line]
    assert len(said) == 1 and "lit as a directional light" in said[0], run.stderr
    assert out.exists()


def test_cli_mpi_input_error_said_once(tmp_path):
    """A mistake every rank meets before rendering (here: no such file) is one line, rank 0's."""
    out = tmp_path / "mpi.png"
    run = mpiexec(2, BIN / "mspp", "render", tmp_path / "missing.nrrd", "-o", out, "--mpi")
    assert run.returncode == 2, (run.stdout, run.stderr)
    err = [line for line in run.stderr.splitlines() if "mspp: error:" in line]
    assert len(err) == 1 and err[0].startswith("mspp: error:"), run.stderr
    assert "missing.nrrd" in err[0] and "Traceback" not in run.stderr
    assert not out.exists()


def test_cli_mpi_lazy_store(tmp_path, gl):
    """--lazy --mpi on a zarr store: each rank reads the bricks it keeps from their chunks;
    the image equals the single-process one."""
    zarr = pytest.importorskip("zarr")
    a = (mpi_case.scene().data * 200).astype(np.uint8)
    store = tmp_path / "v.zarr"
    z = zarr.open_array(str(store), mode="w", shape=a.shape, chunks=(8, 8, 8), dtype="u1")
    z[:] = a
    flags = ["--size", "48x48", "--window", "0,200", "--light-dir", "1,0.2,0.1"]
    flags += ["--light-space", "world", "--missing-chunks", "fill", "--method", "mspp"]
    _mpi_against_serial(tmp_path, gl, store, flags, "--lazy")


class _Comm:
    """Rank 0 of 2, whose peer's planning outcome is ``peer`` (what ``allgather`` returns)."""

    rank, size = 0, 2

    def __init__(self, peer):
        self.peer = peer

    def allgather(self, mine):
        return [mine, self.peer if self.peer != "same" else mine]


def test_ranks_agree_on_the_plan(gl):
    """A mistake on another rank is raised here too, and so is a plan that differs."""
    from mspp.mpi import SortLastRenderer

    vol = mpi_case.scene()
    with SortLastRenderer(_Comm(("boom: the other rank failed", None)), size=(8, 8), ctx=gl) as r:
        with pytest.raises(InputError, match="boom: the other rank failed"):
            r._plan(vol, Share(0, 2), dict(brick_size=16, **mpi_case.KW))
    with SortLastRenderer(_Comm((None, ("another", "plan"))), size=(8, 8), ctx=gl) as r:
        with pytest.raises(InputError, match="the MPI ranks planned different frames"):
            r._plan(vol, Share(0, 2), dict(brick_size=16, **mpi_case.KW))
    with SortLastRenderer(_Comm("same"), size=(8, 8), ctx=gl) as r:
        plan = r._plan(vol, Share(0, 2), dict(brick_size=16, **mpi_case.KW))
        assert plan.bricks.layout.grid == (2, 2, 2) and r.renderer.share is None
