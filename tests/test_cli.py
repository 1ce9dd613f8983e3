"""The ``mspp`` command: good runs write images; bad input gets one line, exit 2, no output."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from mspp.cli import main


def _npy(tmp_path, shape=(20, 24, 28)):
    z, y, x = np.mgrid[0 : shape[0], 0 : shape[1], 0 : shape[2]]
    r2 = (x - shape[2] / 2) ** 2 + (y - shape[1] / 2) ** 2 + (z - shape[0] / 2) ** 2
    path = tmp_path / "ball.npy"
    np.save(path, (r2 < (min(shape) / 3) ** 2).astype(np.float32))
    return path


def test_render_npy_with_stats(tmp_path, gl, capsys):
    src, out = _npy(tmp_path), tmp_path / "out.png"
    code = main(
        [
            "render",
            str(src),
            "-o",
            str(out),
            "--size",
            "48x40",
            "--slices",
            "32",
            "--stats",
            "--tf",
            "grayscale",
            "--light-dir",
            "1,-1,-1",
        ]
    )
    assert code == 0
    img = np.asarray(Image.open(out))
    assert img.shape == (40, 48, 4)
    text = capsys.readouterr().out
    assert "render-target switches" in text and "GPU time" in text


def test_engine_mspp_matches_half_angle_and_no_shadows_is_brighter(tmp_path, gl, datasets):
    eng = str(datasets / "engine.nrrd")
    common = ["--size", "160x160", "--slices", "128", "--light-size", "160", "--tf", "engine"]
    a, b, c = (tmp_path / f"{k}.png" for k in "abc")
    assert (
        main(["render", eng, "-o", str(a), "--method", "mspp", "--slices-per-pass", "4", *common])
        == 0
    )
    assert main(["render", eng, "-o", str(b), "--method", "half-angle", *common]) == 0
    assert main(["render", eng, "-o", str(c), "--no-shadows", *common]) == 0
    ia, ib, ic = (np.asarray(Image.open(p)).astype(int) for p in (a, b, c))
    assert np.abs(ia - ib).max() <= 2
    assert ic[..., :3].mean() > ia[..., :3].mean() + 2


def test_more_slices_per_pass_than_targets_without_shadows(tmp_path, gl):
    out = tmp_path / "n16.png"
    argv = ["render", str(_npy(tmp_path)), "-o", str(out), "--size", "32x32", "--slices", "40"]
    assert main([*argv, "--slices-per-pass", "16", "--no-shadows"]) == 0
    assert np.asarray(Image.open(out)).shape == (32, 32, 4)


def test_demo_and_info(tmp_path, gl, capsys):
    out = tmp_path / "demo.png"
    assert main(["demo", "-o", str(out), "--size", "64x64", "--slices", "48"]) == 0
    assert np.asarray(Image.open(out)).shape == (64, 64, 4)
    src = _npy(tmp_path)
    assert main(["info", str(src)]) == 0
    text = capsys.readouterr().out
    assert "28 x 24 x 20" in text and "float32" in text


BAD = [
    (["render", "{missing}", "-o", "{out}"], "input not found"),
    (["render", "{src}", "-o", "{out}", "--size", "12by5"], "size must look like"),
    (["render", "{src}", "-o", "{out}", "--size", "0x5"], "size must be"),
    (["render", "{src}", "-o", "{out}", "--method", "mspp", "--slices-per-pass", "9"], "1..8 sl"),
    (["render", "{src}", "-o", "{out}", "--slices-per-pass", "65"], "--slices-per-pass"),
    (["render", "{src}", "-o", "{out}", "--slices", "many"], "--slices must be an integer"),
    (["render", "{src}", "-o", "{out}", "--light-size", "big"], "--light-size must be an int"),
    (["render", "{src}", "-o", "{out}", "--quality", "0"], "--quality must lie in"),
    (["render", "{src}", "-o", "{out}", "--slices-per-pass", "0"], "--slices-per-pass"),
    (["render", "{src}", "-o", "{out}", "--method", "raycast"], "invalid choice"),
    (["render", "{src}", "-o", "{out}", "--light-dir", "1,2"], "3 comma-separated"),
    (["render", "{src}", "-o", "{out}", "--light-dir", "0,0,0"], "must not be zero"),
    (["render", "{src}", "-o", "{out}", "--window", "5,1"], "LO < HI"),
    (["render", "{src}", "-o", "{out}", "--tf", "rainbowz"], "unknown transfer function"),
    (["render", "{src}", "-o", "{out}", "--tf", "{missing}.json"], "not found"),
    (["render", "{src}", "-o", "{out}", "--background", "0.5,1.5,0"], "colour components"),
    (["render", "{txt}", "-o", "{out}"], "unknown volume format"),
    (["render", "{src}", "-o", "{dir}/nope/x.png"], "does not exist"),
    (["render", "{src}", "-o", "{dir}/x.gif2"], "must end in"),
    (["info", "{missing}"], "input not found"),
    (["render", "{badnpy}", "-o", "{out}"], "cannot read NumPy"),
    (["render", "{src}", "-o", "{dir}/x.jpg", "--transparent"], "needs an image format with alpha"),
    (["render", "{src}", "-o", "{dir}/x.gif", "--turntable", "4", "--transparent"], "no alpha"),
    (["render", "{src}", "-o", "{out}", "--fps", "10"], "--fps applies to a turntable"),
    (["render", "{src}", "-o", "{out}", "--elevation-sweep", "10"], "--elevation-sweep applies"),
    (["render", "{src}", "-o", "{dir}/x.gif", "--turntable", "2", "--fps", "0"], "(0, 120]"),
    (
        ["render", "{src}", "-o", "{dir}/x.gif", "--turntable", "2", "--elevation-sweep", "95"],
        "[0, 89]",
    ),
    (["render", "{src}", "-o", "{out}", "--up", "-w"], "--up"),
]


@pytest.mark.parametrize("argv,message", BAD, ids=[m for _, m in BAD])
def test_bad_input_one_line_exit_2_no_output(tmp_path, capsys, argv, message):
    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    badnpy = tmp_path / "bad.npy"
    badnpy.write_bytes(b"\x93NUMPY garbage")
    names = dict(
        src=_npy(tmp_path),
        out=tmp_path / "out.png",
        missing=tmp_path / "missing.nrrd",
        txt=txt,
        dir=tmp_path,
        badnpy=badnpy,
    )
    args = [a.format(**names) for a in argv]
    with pytest.raises(SystemExit) as exc:
        code = main(args)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mspp: error:") and message in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out.png").exists()
    assert not list(tmp_path.glob(".mspp-*"))


def test_slices_per_pass_beyond_the_gpus_targets_is_the_renderers_one_line(
    tmp_path, capsys, make_renderer
):
    # the CLI does not know the GPU's colour attachments: the renderer checks n against them
    n = make_renderer((8, 8)).max_targets + 1
    src, out = _npy(tmp_path), tmp_path / "out.png"
    common = ["-o", str(out), "--size", "16x16", "--slices", "8", "--method", "mspp"]
    assert main(["render", str(src), *common, "--slices-per-pass", str(n)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"mspp: error: mspp takes 1..{n - 1} slices per pass on this GPU, got {n}"
    assert main(["compare", str(src), *common, "--compare-n", f"2,{n}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"mspp: error: --compare-n values must lie in 1..{n - 1} for mspp"
    assert not out.exists() and not list(tmp_path.glob(".mspp-*"))


def test_console_script_has_no_traceback(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mspp.cli",
            "render",
            str(tmp_path / "no.nrrd"),
            "-o",
            str(tmp_path / "o.png"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_illumination_flags_inset_compare_and_turntable(tmp_path, gl, capsys):
    src = _npy(tmp_path)
    common = ["--size", "48x40", "--slices", "32", "--light-size", "48"]
    plain, lit = tmp_path / "plain.png", tmp_path / "lit.png"
    assert main(["render", str(src), "-o", str(plain), *common]) == 0
    assert (
        main(
            [
                "render",
                str(src),
                "-o",
                str(lit),
                *common,
                "--translucency",
                "0.5",
                "--shadow-tint",
                "1,0.6,0.3",
                "--shading",
                "phong",
                "--light-color",
                "255,240,200",
                "--inset-attenuation",
            ]
        )
        == 0
    )
    a, b = (np.asarray(Image.open(p)).astype(int) for p in (plain, lit))
    assert a.shape == b.shape and np.abs(a - b).max() > 10
    fig = tmp_path / "cmp.png"
    assert main(["compare", str(src), "-o", str(fig), *common, "--compare-n", "2,4"]) == 0
    assert np.asarray(Image.open(fig)).shape == (80, 3 * 48, 4)
    assert "mspp n=4: PSNR" in capsys.readouterr().out
    spin = tmp_path / "spin.gif"
    assert main(["render", str(src), "-o", str(spin), *common, "--turntable", "3"]) == 0
    assert spin.exists()


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--turntable", "4"], "--turntable writes"),
        (["--inset-attenuation", "--no-shadows"], "needs a shadowed frame"),
        (["--translucency", "2"], "translucency must lie"),
        (["--shading", "toon"], "invalid choice"),
    ],
)
def test_bad_illumination_input(tmp_path, capsys, argv, message):
    out = tmp_path / "out.png"
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(
            main(
                [
                    "render",
                    str(_npy(tmp_path)),
                    "-o",
                    str(out),
                    "--size",
                    "16x16",
                    "--slices",
                    "8",
                    *argv,
                ]
            )
        )
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not out.exists() and not list(tmp_path.glob(".mspp-*"))


def test_negative_vectors_after_an_option(tmp_path, gl):
    from mspp.cli import join_negative_lists

    assert join_negative_lists(["--light-dir", "-1,-1,-1", "--azimuth", "-30"]) == [
        "--light-dir=-1,-1,-1",
        "--azimuth",
        "-30",
    ]
    assert join_negative_lists(["--window", "-1000,400"]) == ["--window=-1000,400"]
    # an axis: only after --up (elsewhere -z would be an unknown option, as it should)
    assert join_negative_lists(["--up", "-z", "--ground", "-x"]) == ["--up=-z", "--ground", "-x"]
    out = tmp_path / "o.png"
    assert (
        main(
            [
                "render",
                str(_npy(tmp_path)),
                "-o",
                str(out),
                "--size",
                "16x16",
                "--slices",
                "8",
                "--light-dir",
                "-1,-0.5,-1",
            ]
        )
        == 0
    )
    # --up -z without "=": the same image as --up=-z, and not the default +y
    src = str(_npy(tmp_path, shape=(12, 20, 28)))
    common = ["--size", "24x24", "--slices", "16", "--light-size", "32"]
    shots = {}
    for name, up in (("spaced", ["--up", "-z"]), ("joined", ["--up=-z"]), ("default", [])):
        shots[name] = tmp_path / f"{name}.png"
        assert main(["render", src, "-o", str(shots[name]), *common, *up]) == 0
    spaced, joined, default = (np.asarray(Image.open(shots[k])).astype(int) for k in shots)
    assert np.array_equal(spaced, joined) and np.abs(spaced - default).max() > 20
