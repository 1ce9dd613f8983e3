"""Hostile input for the readers other than NRRD (issue 12): decompression bombs decoded into
the memory budget (downsampled while they are read, or refused in one line), declared sizes
checked before anything is allocated, truncated and inconsistent files, and spacings that
cannot be used repaired with one warning. Memory is measured in a child process (its peak
resident set), so memory-mapped pages and the parsers' own buffers count too."""

from __future__ import annotations

import gzip
import os
import resource
import subprocess
import sys
import warnings

import numpy as np
import pytest

import mspp
from mspp.cli import main
from mspp.errors import MsppWarning

MIB = 2**20


def _cli(capsys, *argv) -> tuple[int, list[str], str]:
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err.strip().splitlines(), out


def _one_error(capsys, *argv) -> str:
    code, lines, _ = _cli(capsys, *argv)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("mspp: error:"), lines
    return lines[0]


def _one_warning(capsys, *argv) -> str:
    code, lines, out = _cli(capsys, *argv)
    assert code == 0 and len(lines) == 1 and lines[0].startswith("mspp: warning:"), lines
    return lines[0]


def _peak_info(path, *args, limit_mib: int | None = None) -> tuple[subprocess.CompletedProcess, int]:
    """``mspp info PATH ARGS`` in a child: the run and the child's peak resident set (bytes)."""

    def cap():
        if limit_mib is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_mib * MIB, limit_mib * MIB))

    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    run = subprocess.run(
        [sys.executable, "-m", "mspp.cli", "info", str(path), *map(str, args)],
        preexec_fn=cap,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    assert "Traceback" not in run.stderr, run.stderr
    # ru_maxrss of the children is the largest of any: only a new maximum is this child's
    return run, max(peak, before) * 1024 if peak > before else -1


# -- the shared streaming decoder ------------------------------------------------------------


def test_gzip_members_ending_on_a_decode_chunk_are_read_once(tmp_path):
    """Two gzip members of twice the decoder's 2 MiB output chunk each: zlib then gives the
    bytes after the first member both as unused data and as unconsumed input; reading both
    repeated the second member (and, over many members, grew without bound)."""
    a = np.arange(512 * 128 * 128, dtype=np.uint32).astype(np.uint8).reshape(512, 128, 128)
    head = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 128 128 512\nencoding: gzip\n\n"
    raw = a.tobytes()
    half = len(raw) // 2
    p = tmp_path / "m.nrrd"
    p.write_bytes(head + gzip.compress(raw[:half]) + gzip.compress(raw[half:]))
    assert np.array_equal(mspp.load(p).data, a)
