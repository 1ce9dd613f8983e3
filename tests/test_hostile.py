"""Hostile input, second pass (issue 12): paths that are not files, outputs that cannot be
written, values at the ends of their type, deeply nested JSON, spacings that cannot be used,
constant volumes, and NumPy's own warnings. Every case ends in one ``mspp: error:`` line and
exit 2, or one ``mspp: warning:`` line and a correct result; never a traceback or a hang."""

from __future__ import annotations

import os
import signal
import warnings

import nrrd
import numpy as np
import pytest
from mspp import TransferFunction
from mspp.cli import main

RAMP_TF = TransferFunction(color=((0, 0, 0, 0), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))
SMALL = ["--size", "32x32", "--slices", "16"]


def _mspp(capsys, *argv) -> tuple[int, list[str], str]:
    """Run the CLI with NumPy's RuntimeWarnings as errors: (status, stderr lines, stdout)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err.strip().splitlines(), out


def _one_error(capsys, *argv) -> str:
    code, lines, _ = _mspp(capsys, *argv)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("mspp: error:"), lines
    return lines[0]


@pytest.fixture
def alarm():
    """Fail a test that blocks (opening a FIFO waits for a writer) instead of hanging."""

    def expired(*_):
        raise TimeoutError("blocked")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _write(path, a, **header):
    nrrd.write(str(path), a, {"encoding": "raw", **header}, index_order="C")
    return path


# -- 1. paths that are not regular files -----------------------------------------------------


@pytest.mark.parametrize("command", ["info", "render"])
def test_a_fifo_is_refused_without_opening_it(tmp_path, capsys, alarm, command):
    fifo = tmp_path / "f.nrrd"
    os.mkfifo(fifo)
    out = tmp_path / "out.png"
    extra = ["-o", out] if command == "render" else []
    assert "FIFO" in _one_error(capsys, command, fifo, *extra)
    assert "FIFO" in _one_error(capsys, command, fifo, "--format", "nrrd", *extra)
    assert "character device" in _one_error(capsys, command, "/dev/zero", *extra)
    assert not out.exists()


def test_a_fifo_transfer_function_is_refused(tmp_path, capsys, alarm):
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    fifo = tmp_path / "tf.json"
    os.mkfifo(fifo)
    out = tmp_path / "out.png"
    assert "FIFO" in _one_error(capsys, "render", src, "-o", out, "--tf", fifo)
    assert not out.exists()


# -- 2. an output that is a directory --------------------------------------------------------


def test_an_output_that_is_a_directory_is_refused_before_rendering(tmp_path, capsys):
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    (tmp_path / "d.png").mkdir()
    (tmp_path / "d.gif").mkdir()
    line = _one_error(capsys, "render", src, "-o", tmp_path / "d.png", *SMALL)
    assert "is a directory" in line
    line = _one_error(
        capsys, "render", src, "-o", tmp_path / "d.gif", "--turntable", "2", *SMALL
    )
    assert "is a directory" in line
    assert "is a directory" in _one_error(
        capsys, "info", src, "--histogram", tmp_path / "d.png"
    )
    assert not list(tmp_path.glob(".mspp-*"))


def test_a_failed_write_leaves_no_file(tmp_path):
    from mspp.errors import MsppError
    from mspp.output import save_image

    with pytest.raises(MsppError, match="cannot write"):
        save_image(np.zeros((2, 2, 3), np.uint8), tmp_path / "nope" / "x.png")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(MsppError, match="cannot write"):
        save_image(np.zeros((2, 2, 3), np.uint8), tmp_path / "d.png")
    assert not list(tmp_path.glob(".mspp-*"))


# -- 5. deeply nested JSON -------------------------------------------------------------------


def test_deeply_nested_json_is_one_error(tmp_path, capsys):
    from mspp.errors import InputError
    from mspp.viewer.script import load_script

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    src = _write(tmp_path / "v.nrrd", np.zeros((2, 2, 2), np.uint8))
    line = _one_error(capsys, "render", src, "-o", tmp_path / "o.png", "--tf", deep)
    assert "nested too deeply" in line
    with pytest.raises(InputError, match="nested too deeply"):
        load_script(deep)
    car = tmp_path / "r.raw"
    car.write_bytes(bytes(8))
    (tmp_path / "r.raw.json").write_text(
        '{"dims": ' + "[" * 100000 + "]" * 100000 + "}"
    )
    assert "nested too deeply" in _one_error(capsys, "info", car)
