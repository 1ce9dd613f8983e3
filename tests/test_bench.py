"""``mspp bench``: the quick mode as a smoke test (every case rendered, the counts match the
algorithms' formulas, the three outputs exist and parse), the cases and summaries, and the
command's one-line errors. No test looks at a time."""

from __future__ import annotations

import csv

import importlib
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mspp
from mspp.bench import PAPER_TABLES, Summary, custom_table, paper_table
from mspp.bench.cases import OVERHEAD_TABLE
from mspp.bench.overhead import FLOOR_PASSES, LP_ENV, Threading, rasteriser_threads
from mspp.bench.report import OVERHEAD_COLUMNS, read_csv
from mspp.cli import main


def expected_counts(method: str, n: int, shadows: bool, slices: int) -> int:
    """Passes (= draw calls) of one frame, the final resolve included (ALGORITHMS.md §3-5, 7)."""
    if method == "view-aligned":
        return 2
    if method == "half-angle":
        return (2 * slices if shadows else slices) + 1
    groups = math.ceil(slices / n)
    per_group = 2 if method == "mspp-fused" else 3  # fused: light and eye; MSPP: + attenuation
    return (per_group * groups if shadows else groups) + 1


def light_targets(method: str, n: int, shadows: bool) -> int:
    if not shadows or method == "view-aligned":
        return 0
    return n + 1 if method == "mspp" else 1


def markdown_grids(text: str) -> list[list[list[str]]]:
    """Every Markdown table of ``text`` as rows of cells (header included, rule left out)."""
    grids, current = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            if not re.fullmatch(r"\|[-:|]+\|", line):
                current.append([c.strip() for c in line.strip("|").split("|")])
        elif current:
            grids.append(current)
            current = []
    return grids


def test_quick_smoke(tmp_path, gl, datasets, capsys):
    out = tmp_path / "results"
    engine = str(datasets / "engine.nrrd")
    assert main(["bench", "--quick", "--no-progress", "-o", str(out), "--datasets", engine]) == 0
    stem = out / "quick-table1-2"
    md, csv_path, png = (stem.with_suffix(s) for s in (".md", ".csv", ".png"))
    assert f"wrote {md}" in capsys.readouterr().out

    rows = read_csv(csv_path)
    t1, t2 = PAPER_TABLES["1"], PAPER_TABLES["2"]
    assert len(rows) == 2 * (len(t1.cases) + len(t2.cases))  # two slice counts each
    for row in rows:
        method, n, slices = row["method"], int(row["slices_per_pass"]), int(row["slices"])
        shadows = row["shadows"] == "1"
        assert shadows == (row["table"] == "2")
        assert int(row["frames"]) == 2  # both timed frames rendered and timed
        for col in ("gpu_ms_median", "wall_ms_median", "gpu_ms_p25", "wall_ms_max"):
            assert float(row[col]) >= 0
        count = expected_counts(method, n, shadows, slices)
        assert int(row["passes"]) == int(row["draw_calls"]) == count, row
        assert int(row["buffer_bytes"]) == 64 * 64 * 20 + light_targets(method, n, shadows) * (
            64 * 64 * 4
        )
        assert "llvmpipe" in row["gl"] or row["gl"]
    # half-angle with shadows and MSPP with 4 slices per pass, as the issue spells them out
    ha = next(r for r in rows if r["table"] == "2" and r["method"] == "half-angle")
    assert int(ha["passes"]) == 2 * int(ha["slices"]) + 1
    m4 = next(r for r in rows if r["table"] == "2" and r["slices_per_pass"] == "4")
    assert int(m4["passes"]) == 3 * math.ceil(int(m4["slices"]) / 4) + 1

    text = md.read_text()
    assert "llvmpipe" in text or "renderer:" in text
    grids = markdown_grids(text)
    for table in (t1, t2):
        # the first grid of each section: GPU medians, rows = cases, columns = slice counts
        grid = next(
            g for g in grids if g[0] == ["Case", "16", "32"] and len(g) - 1 == len(table.cases)
        )
        assert [r[0] for r in grid[1:]] == [c.label for c in table.cases]
        assert all(float(cell) >= 0 for r in grid[1:] for cell in r[1:])
    assert "shadowed / unshadowed" in text

    with Image.open(png) as im:
        im.verify()
        assert im.format == "PNG"
    assert png.stat().st_size < 200_000


def test_tables_and_cases():
    t1, t2 = paper_table("1"), paper_table("2")
    assert [c.key for c in t1.cases] == [
        "view-aligned",
        "half-angle",
        "mspp-4",
        "mspp-8",
        "mspp-16",
    ]
    assert not t1.shadows and t2.shadows
    assert [c.slices_per_pass for c in t2.cases] == [1, 2, 3, 4, 5, 6]
    assert t2.slices == (32, 64, 128, 256, 512) and t2.paper["D"][-1] == 10.62
    # other slice counts keep the paper's figures where it has them
    t = paper_table("2", (16, 512))
    assert math.isnan(t.paper["A"][0]) and t.paper["A"][1] == 41.70
    # custom defaults are the paper's cases
    assert custom_table(None, None, True).cases == t2.cases
    assert custom_table(None, None, False).cases == t1.cases
    c = custom_table(["mip", "mspp"], [9, 12], False, (8,))
    assert [(x.label, x.key, x.shadows) for x in c.cases] == [
        ("A", "mip", False),
        ("B", "mspp-9", False),
        ("C", "mspp-12", False),
    ]


def test_summary_leaves_out_missing_timer_results():
    s = Summary.of([float("nan"), 1.0, 2.0, 3.0, 4.0])
    assert (s.count, s.median, s.min, s.max) == (4, 2.5, 1.0, 4.0)
    assert s.p25 == pytest.approx(1.75) and s.p75 == pytest.approx(3.25)
    assert np.isnan(Summary.of([float("nan")]).median) and Summary.of([]).count == 0


BAD = [
    (["--datasets", "{missing}"], "input not found"),
    (["--table", "1", "--methods", "mspp"], "--table sets the cases"),
    (["--table", "3"], "invalid choice"),
    (["--slices-per-pass", "9"], "1..8 slices per pass on this GPU"),
    (["--frames", "0"], "--frames must be in"),
    (["--name", "a/b"], "plain file name"),
    (["--size", "12by5"], "size must look like"),
    (["--table", "overhead", "1"], "--table overhead runs on its own"),
    (["--table", "overhead", "--peers", "vtk"], "--table overhead takes no --peers"),
    (["--gallium-noop"], "--gallium-noop goes with --table overhead only"),
    (["--table", "orbit", "1"], "--table orbit runs on its own"),
    (["--table", "orbit", "--slices", "16", "32"], "--table orbit takes one --slices count"),
]


@pytest.mark.parametrize("argv,message", BAD, ids=[m for _, m in BAD])
def test_bench_errors_one_line_exit_2_no_output(tmp_path, datasets, capsys, argv, message):
    out = tmp_path / "results"
    names = {"missing": tmp_path / "missing.nrrd"}
    args = [a.format(**names) for a in argv]
    if "{missing}" not in argv:
        args += ["--datasets", str(datasets / "engine.nrrd")]
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["bench", "--quick", "--no-progress", "-o", str(out), *args]))
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mspp: error:") and message in lines[0], lines
    assert not out.exists()


def test_missing_default_dataset_and_missing_peers(tmp_path, monkeypatch, capsys):
    import mspp.bench.cli as bench_cli

    monkeypatch.setattr(bench_cli, "__file__", str(tmp_path / "a" / "b" / "c" / "cli.py"))
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "--quick", "-o", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "default dataset Engine not found" in err
    for name in ("vtk", "vispy"):
        peer = importlib.import_module(f"mspp.bench.peers.{name}")
        monkeypatch.setattr(peer, "available", lambda: False)
        argv = ["bench", "--quick", "--peers", name, "--datasets", str(tmp_path / "x.nrrd")]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"--peers {name} needs" in err
        assert "pip install 'mspp[bench]'" in err


def test_vtk_peer(tmp_path, gl, datasets, capsys):
    pytest.importorskip("vtkmodules.vtkRenderingCore", reason="vtk not installed (mspp[bench])")
    out = tmp_path / "r"
    argv = ["bench", "--quick", "--no-progress", "--table", "2", "--slices", "48", "--peers", "vtk"]
    argv += ["-o", str(out), "--size", "96x96", "--datasets", str(datasets / "engine.nrrd")]
    assert main(argv) == 0
    rows = read_csv(out / "quick-table2.csv")
    vtk_rows = [r for r in rows if r["renderer"] == "vtk"]
    assert {r["shadows"] for r in vtk_rows} == {"0", "1"}
    assert all(int(r["frames"]) == 2 and float(r["wall_ms_median"]) > 0 for r in vtk_rows)
    assert "VTK" in vtk_rows[0]["gl"] and "EGL" in vtk_rows[0]["gl"]
    text = (out / "quick-table2.md").read_text()
    iou = [float(x) for x in re.findall(r"overlap ([\d.]+) % \(IoU\)", text)]
    assert len(iou) == 2 and min(iou) > 80  # the two renderers draw the same object
    with Image.open(out / "quick-table2-vtk-engine.png") as im:
        assert im.format == "PNG"


def test_fused_table_with_per_pass_breakdown(tmp_path, gl, datasets, capsys):
    out = tmp_path / "results"
    engine = str(datasets / "engine.nrrd")
    argv = [
        "bench",
        "--table",
        "fused",
        "--slices",
        "24",
        "--size",
        "32x32",
        "--light-size",
        "32",
        "--frames",
        "1",
        "--warmup",
        "0",
        "--breakdown",
        "--no-progress",
        "-o",
        str(out),
        "--datasets",
        engine,
    ]
    assert main(argv) == 0
    text = (out / "tablefused.md").read_text()
    assert "Per-pass time" in text
    grid = next(g for g in markdown_grids(text) if g[0][:3] == ["dataset", "slices", "case"])
    head, rows = grid[0], grid[1:]
    assert len(rows) == 9  # every case of the fused table
    by_case = {r[2]: dict(zip(head, r, strict=True)) for r in rows}
    assert by_case["mspp-fused-16-light/2, shadows"]["fused-light"]
    # the half-side light buffer case renders its light passes at 16x16
    csv_rows = [r for r in read_csv(out / "tablefused.csv") if r["table"] == "fused"]
    sizes = {r["label"]: r["light_size"] for r in csv_rows}
    assert sizes["D"] == "32" and sizes["I"] == "16"
    assert by_case["mspp-4, shadows"]["light-mrt"] and by_case["mspp-4, shadows"]["attenuation"]
    assert by_case["mspp-fused-16, shadows"]["fused-light"]
    assert not by_case["mspp-fused-16, shadows"]["light-mrt"]
    for r in rows:  # the sum column adds the kinds
        cells = dict(zip(head, r, strict=True))
        parts = [float(cells[k]) for k in head[3:-1] if cells[k]]
        assert float(cells["sum"]) == pytest.approx(sum(parts), abs=0.3)


def test_profiled_frame_times_every_pass(make_renderer):
    from mspp import Volume

    vol = Volume(np.random.default_rng(1).random((16, 16, 16)).astype(np.float32))
    r = make_renderer((32, 32))
    r.profile = True
    for method, kinds in (
        ("half-angle", {"eye", "light", "resolve"}),
        ("mspp", {"light-mrt", "eye", "attenuation", "resolve"}),
        ("mspp-fused", {"fused-light", "fused-eye", "resolve"}),
    ):
        r.render(vol, method=method, slices=12)
        assert set(r.stats.breakdown) == kinds
        assert r.stats.gpu_ms == pytest.approx(sum(r.stats.breakdown.values()))
    r.profile = False
    r.render(vol, slices=12)
    assert r.stats.breakdown is None


def run_mspp(argv: list[str], env_drop: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """``mspp ARGV`` in a new Python process on this checkout's package (a fresh GL context)."""
    env = {k: v for k, v in os.environ.items() if k not in env_drop}
    env["PYTHONPATH"] = str(Path(mspp.__file__).resolve().parents[1])
    code = "import sys; from mspp.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, *argv], env=env, capture_output=True, text=True, timeout=300
    )


def test_overhead_table_quick(tmp_path, datasets):
    # A new process: LP_NUM_THREADS only counts before the process's first GL context, and
    # this one already has the session's.
    out = tmp_path / "r"
    argv = ["bench", "--table", "overhead", "--quick", "--no-progress", "-o", str(out)]
    done = run_mspp([*argv, "--datasets", str(datasets / "engine.nrrd")], env_drop=(LP_ENV,))
    assert done.returncode == 0, done.stderr
    md, csv_path = out / "quick-tableoverhead.md", out / "quick-tableoverhead.csv"
    assert f"wrote {md}, {csv_path}" in done.stdout

    rows = read_csv(csv_path, OVERHEAD_COLUMNS)
    cases, floor = rows[:-1], rows[-1]
    assert [r["label"] for r in cases] == [c.label for c in OVERHEAD_TABLE.cases]
    assert [(r["method"], r["slices_per_pass"], r["shadows"]) for r in cases] == [
        ("half-angle", "1", "1"),
        ("mspp", "4", "1"),
        ("mspp", "8", "1"),
        ("mspp-fused", "16", "1"),
        ("view-aligned", "1", "0"),
    ]
    n = 40  # --quick's slice count: a partial last group for every n
    by_method = {(r["method"], int(r["slices_per_pass"])): int(r["passes"]) for r in cases}
    assert by_method == {
        ("half-angle", 1): 2 * n + 1,
        ("mspp", 4): 3 * math.ceil(n / 4) + 1,
        ("mspp", 8): 3 * math.ceil(n / 8) + 1,
        ("mspp-fused", 16): 2 * math.ceil(n / 16) + 1,
        ("view-aligned", 1): 2,
    }
    floor_us = float(floor["us_per_pass"])
    for r in cases:
        method, k, shadows = r["method"], int(r["slices_per_pass"]), r["shadows"] == "1"
        assert int(r["slices"]) == n and int(r["frames"]) == 2
        assert int(r["passes"]) == int(r["draw_calls"]) == expected_counts(method, k, shadows, n)
        assert (r["width"], r["height"], r["light_size"]) == ("8", "8", "8")
        # the derived columns follow from the measured ones
        per_pass = float(r["us_per_frame_median"]) / int(r["passes"])
        assert float(r["us_per_pass"]) == pytest.approx(per_pass, rel=1e-3)
        assert float(r["ratio_to_floor"]) == pytest.approx(per_pass / floor_us, rel=1e-3)
        assert float(r["plan_ms_median"]) > 0 and float(r["submit_ms_median"]) > 0
    assert floor["label"] == "floor" and int(floor["passes"]) == FLOOR_PASSES
    assert float(floor["ratio_to_floor"]) == 1.0 and int(floor["frames"]) == 2
    assert float(floor["us_per_frame_median"]) == pytest.approx(floor_us * FLOOR_PASSES, rel=1e-3)

    text = md.read_text()
    if "llvmpipe" in floor["gl"]:  # the bench set LP_NUM_THREADS=0 itself, and it took effect
        assert {r["lp_num_threads_0"] for r in rows} == {"1"}
        assert "LP_NUM_THREADS=0 in effect (set by the bench)" in text
    assert f"GL renderer: {floor['gl']}" in text
    grid = next(g for g in markdown_grids(text) if g[0][:3] == ["Case", "", "passes"])
    assert [r[0] for r in grid[1:]] == [*(c.label for c in OVERHEAD_TABLE.cases), "floor"]
    assert [int(r[2]) for r in grid[1:]] == [int(r["passes"]) for r in rows]
    assert re.search(r"fused MSPP n=16 frame / view-aligned frame: [\d.]+", text)


def test_overhead_table_on_the_noop_driver(tmp_path, datasets):
    """--gallium-noop: Mesa's no-op driver validates and draws nothing; the table says so."""
    out = tmp_path / "r"
    argv = ["bench", "--table", "overhead", "--quick", "--no-progress", "--gallium-noop"]
    argv += ["-o", str(out), "--datasets", str(datasets / "engine.nrrd"), "--no-preintegration"]
    done = run_mspp(argv, env_drop=(LP_ENV, "GALLIUM_NOOP"))
    assert done.returncode == 0, done.stderr
    rows = read_csv(out / "quick-tableoverhead.csv", OVERHEAD_COLUMNS)
    assert {r["gl"].split(" /")[0] for r in rows} == {"NOOP"}
    text = (out / "quick-tableoverhead.md").read_text()
    assert "GL renderer: NOOP" in text
    assert "float32 buffers, point-sampled slices (the paper's)" in text


@pytest.mark.parametrize("preintegrate", [True, False])
def test_bench_frames_sample_as_the_options_say(make_renderer, datasets, preintegrate):
    """--no-preintegration (the paper's point-sampled slices) reaches every timed frame."""
    from mspp.bench.runner import BenchScene, RunOptions, render_case

    vol = mspp.load(datasets / "engine.nrrd")
    scene = BenchScene(
        "Engine",
        vol,
        mspp.TransferFunction.preset("engine"),
        mspp.Camera(),
        mspp.DirectionalLight(),
    )
    opts = RunOptions(size=(16, 16), light_size=16, preintegrate=preintegrate)
    r = make_renderer(size=(16, 16))
    for case in OVERHEAD_TABLE.cases:
        render_case(r, scene, case, 24, scene.camera, opts)
        assert r._last.frame.preintegrate is preintegrate, case.label


def test_overhead_refused_where_llvmpipe_already_has_threads(
    tmp_path, gl, datasets, capsys, monkeypatch
):
    if "llvmpipe" not in gl.info["GL_RENDERER"] or not rasteriser_threads():
        pytest.skip("this process's llvmpipe rasterises in the calling thread already")
    monkeypatch.delenv(LP_ENV, raising=False)
    out = tmp_path / "r"
    argv = ["bench", "--table", "overhead", "--quick", "--no-progress", "-o", str(out)]
    assert main([*argv, "--datasets", str(datasets / "engine.nrrd")]) == 2
    assert LP_ENV not in os.environ  # set for the context, then taken back
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mspp: error: --table overhead needs llvmpipe")
    assert "LP_NUM_THREADS=0 mspp bench --table overhead" in lines[0]
    assert not out.exists()


def test_threading_line():
    t = Threading("llvmpipe (LLVM 15.0.6, 256 bits)", None, 0)
    assert t.single and "LP_NUM_THREADS=0 in effect (set by the bench)" in t.describe()
    t = Threading("llvmpipe (LLVM 15.0.6, 256 bits)", "2", 2)
    assert t.single is False and "NOT in effect (LP_NUM_THREADS=2 from the environment)" in (
        t.describe()
    )
    t = Threading("NVIDIA H100/PCIe/SSE2", None, None)
    assert t.single is None and "not applicable" in t.describe()


def test_vispy_peer_draws_where_mspp_draws(tmp_path, datasets):
    # vispy must be installed with its 3-D texture path (PyOpenGL); a new process, since vispy's
    # EGL context becomes the current one
    pytest.importorskip("vispy", reason="vispy not installed (mspp[bench])")
    pytest.importorskip("OpenGL.GL", reason="PyOpenGL not installed (mspp[bench])")
    block = np.zeros((40, 32, 24), np.float32)  # an off-centre box in an anisotropic grid
    block[5:30, 4:20, 3:15] = 1.0
    np.save(tmp_path / "block.npy", block)
    tf = {"name": "block", "color": [[0, 1, 1, 1], [1, 1, 1, 1]]}
    tf["opacity"] = [[0, 0], [0.5, 0], [0.6, 0.4], [1, 0.4]]
    (tmp_path / "block.json").write_text(json.dumps(tf))
    out = tmp_path / "r"
    argv = ["bench", "--quick", "--no-progress", "--table", "1", "--slices", "64"]
    argv += ["--peers", "vispy", "--size", "96x64", "--azimuth", "75", "--elevation", "35"]
    argv += ["--tf", str(tmp_path / "block.json"), "--window", "full"]
    done = run_mspp([*argv, "-o", str(out), "--datasets", str(tmp_path / "block.npy")])
    assert done.returncode == 0, done.stderr

    rows = read_csv(out / "quick-table1.csv")
    vispy_rows = [r for r in rows if r["renderer"] == "vispy"]
    assert len(vispy_rows) == 1 and vispy_rows[0]["shadows"] == "0"
    assert int(vispy_rows[0]["frames"]) == 2 and float(vispy_rows[0]["wall_ms_median"]) > 0
    assert "vispy" in vispy_rows[0]["gl"] and "EGL" in vispy_rows[0]["gl"]
    beside = [r for r in rows if r["table"] == "vispy" and r["renderer"] == "mspp"]
    assert {r["method"] for r in beside} == {"view-aligned", "half-angle", "mspp", "mspp-fused"}
    assert {r["shadows"] for r in beside} == {"0"}

    text = (out / "quick-table1.md").read_text()
    found = re.search(
        r"overlap ([\d.]+) % \(IoU\); silhouette boxes \(rows, columns\) \(([\d, ]+)\) and"
        r" \(([\d, ]+)\)",
        text,
    )
    assert found, text
    iou = float(found[1])
    vispy_box, mspp_box = ([int(v) for v in found[k].split(",")] for k in (2, 3))
    # the same framing: the box covers a good part of the image, at the same place in both
    assert vispy_box[1] - vispy_box[0] > 10 and vispy_box[3] - vispy_box[2] > 10
    assert max(abs(a - b) for a, b in zip(vispy_box, mspp_box, strict=True)) <= 2
    assert iou > 90
    with Image.open(out / "quick-table1-vispy-block.png") as im:
        assert im.format == "PNG"


def test_orbit_table_quick(tmp_path, gl, datasets, capsys):
    out = tmp_path / "r"
    argv = ["bench", "--table", "orbit", "--quick", "--no-progress", "-o", str(out)]
    assert main([*argv, "--datasets", str(datasets / "engine.nrrd")]) == 0
    md = (out / "quick-orbit.md").read_text()
    # the light volume is built before the orbit and never again during it
    assert "rebuilt during the orbit: 0 times" in md
    assert "(a) / (b) = " in md and "(c) / ((a) + build / 4) = " in md
    rows = list(csv.reader((out / "quick-orbit.csv").read_text().splitlines()))
    assert [r[0] for r in rows[1:]] == [
        "(a) fused MSPP n = 16, light volume",
        "(b) fused MSPP n = 16, no shadows",
        "(c) fused MSPP n = 16, shadows",
        "(d) half-angle, shadows",
        "build",
    ]
    assert rows[-1][-1] == "3"  # three timed builds
    assert "light volume build" in capsys.readouterr().out


def test_big_table_quick(tmp_path, gl, capsys):
    """``--table big --quick``: a 128^3 store written on the fly, every case rendered, lazy
    bricked (streamed within 1 MiB, some bricks skipped) and downsampled; no timing checked."""
    out = tmp_path / "results"
    assert main(["bench", "--table", "big", "--quick", "--no-progress", "-o", str(out)]) == 0
    assert f"wrote {out / 'quick-big.md'}" in capsys.readouterr().out
    rows = [r for r in (out / "quick-big.md").read_text().splitlines() if r.startswith("| 128")]
    assert len(rows) == 6
    lazy = [r.split(" | ") for r in rows if "bricked (lazy)" in r]
    small = [r.split(" | ") for r in rows if "downsampled" in r]
    assert len(lazy) == len(small) == 3
    for r in lazy:
        drawn, skipped = (int(x) for x in r[5].split(" (")[0].split(" / "))
        assert drawn > 0 and skipped > 0 and "streamed" in r[5]
        assert float(r[4].split()[0]) <= 1.0  # MiB resident: within the budget
    assert all(r[3] == "64 x 64 x 64" and r[5] == "one texture" for r in small)
    assert list(tmp_path.glob("results/mspp-big-*")) == []  # the store is removed
