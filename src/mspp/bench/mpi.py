"""``mspp bench --table parallel``, its sort-last half: one frame's time on 1, 2 and 4 MPI ranks
(:mod:`mspp.mpi`, ALGORITHMS.md §10) and where it goes: the allreduces of the light layers,
their read-back and write, the eye partials' gather and composite, and the traffic.

Each count of ranks is one ``mpiexec -n R python -m mspp.bench.mpi JOB OUT`` started from here
(MPI does the transport); the job is the pickled scene and options. Every rank renders the
orbit's first camera ``warmup`` times untimed, then ``frames`` times, each frame after a
barrier; rank 0's wall time per frame (planning, the passes, the reductions, the composite,
the read-back) is the frame time. Rank 0's last image is checked against the single-process
one (within 2/255, what the sort-last frame promises).
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import MsppError
from ..renderer import Renderer
from ..scene import RenderSettings
from .runner import BenchScene, RunOptions

__all__ = ["MPIRun", "mpi_markdown", "run_mpi", "write_mpi_csv"]

TOLERANCE = 2
TIMES = ("wait_ms", "allreduce_ms", "readback_ms", "composite_ms")
"""Largest difference (of 255) of a sort-last image from the single-process one."""


@dataclass(frozen=True)
class MPIRun:
    """One method on ``ranks`` ranks (0: one process, no MPI); times in ms per frame (means),
    bytes per frame and rank."""

    method: str
    ranks: int
    frames: int
    frame_ms: float
    allreduce_ms: float = 0.0
    wait_ms: float = 0.0
    readback_ms: float = 0.0
    composite_ms: float = 0.0
    allreduces: int = 0
    allreduce_bytes: int = 0
    composite_bytes: int = 0
    max_diff: int = 0

    @property
    def label(self) -> str:
        return "one process" if self.ranks == 0 else f"{self.ranks} rank{'s' * (self.ranks > 1)}"


def _settings(opts: RunOptions) -> RenderSettings:
    return RenderSettings(
        light_size=opts.light_size, precision=opts.precision, background=opts.background
    )


def mpiexec() -> str:
    """The ``mpiexec`` beside this Python (the ``mpich`` wheel's), else the one on PATH."""
    beside = Path(sys.executable).with_name("mpiexec")
    found = str(beside) if beside.exists() else shutil.which("mpiexec")
    if found is None:
        raise MsppError("the MPI runs need mpiexec and mpi4py: pip install 'mspp[mpi]'")
    return found


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PMI_SIZE", "PMI_RANK", "PMI_FD")}
    # processes on this machine only; Open MPI's permissions to run as root and oversubscribe
    env.setdefault("HYDRA_LAUNCHER", "fork")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    return env


def run_mpi(
    scene: BenchScene,
    opts: RunOptions,
    ranks: Sequence[int] = (1, 2, 4),
    methods: Sequence[str] = ("half-angle", "mspp", "mspp-fused"),
    advance: Callable[[str], None] | None = None,
) -> list[MPIRun]:
    """Per method, the frame in one process, then on each count of ranks; :class:`MsppError`
    should a sort-last image differ from the single-process one by more than 2/255."""
    step = advance or (lambda text: None)
    kw = {"tf": scene.tf, "light": scene.light, "camera": scene.camera}
    serial, runs = {}, []
    with Renderer(size=opts.size, settings=_settings(opts)) as r:
        for m in methods:
            for _ in range(max(opts.warmup, 1)):
                r.render(scene.volume, method=m, **kw)
            t0 = time.perf_counter()
            for _ in range(opts.frames):
                serial[m] = r.render(scene.volume, method=m, **kw)
            ms = (time.perf_counter() - t0) * 1e3 / opts.frames
            runs.append(MPIRun(m, 0, opts.frames, ms))
            step("one process")
    exe = mpiexec()
    with tempfile.TemporaryDirectory(prefix="mspp-bench-mpi-") as tmp:
        job = Path(tmp) / "job.pickle"
        job.write_bytes(pickle.dumps((scene, opts, list(methods))))
        for n in ranks:
            out = Path(tmp) / f"out{n}"
            cmd = [exe, "-n", str(n), sys.executable, "-m", "mspp.bench.mpi", str(job), str(out)]
            done = subprocess.run(cmd, capture_output=True, text=True, env=_env())
            if done.returncode != 0:
                tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
                raise MsppError(f"mpiexec -n {n} failed ({done.returncode}): {tail[0]}")
            result = json.loads(out.with_suffix(".json").read_text())
            images = np.load(out.with_suffix(".npz"))
            for m in methods:
                diff = int(np.abs(images[m].astype(int) - serial[m]).max())
                if diff > TOLERANCE:
                    raise MsppError(f"{m} on {n} ranks differs from one process by {diff}/255")
                runs.append(MPIRun(**result[m], max_diff=diff))
            step(f"{n} ranks")
    return runs


def _child(job: Path, out: Path) -> None:
    """Under ``mpiexec``: render the job's frames on this rank; rank 0 writes the results."""
    from ..mpi import SortLastRenderer

    scene, opts, methods = pickle.loads(job.read_bytes())
    kw = {"tf": scene.tf, "light": scene.light, "camera": scene.camera}
    results, images = {}, {}
    with SortLastRenderer(size=opts.size, settings=_settings(opts)) as r:
        comm = r.comm
        for m in methods:
            for _ in range(max(opts.warmup, 1)):
                r.render(scene.volume, method=m, **kw)
            totals = dict.fromkeys(("frame_ms", *TIMES), 0.0)
            for _ in range(opts.frames):
                comm.Barrier()
                t0 = time.perf_counter()
                image = r.render(scene.volume, method=m, **kw)
                totals["frame_ms"] += (time.perf_counter() - t0) * 1e3
                s = r.mpi_stats
                for k in TIMES:
                    totals[k] += getattr(s, k)
            s = r.mpi_stats
            results[m] = {
                "method": m,
                "ranks": r.ranks,
                "frames": opts.frames,
                **{k: v / opts.frames for k, v in totals.items()},
                "allreduces": s.allreduces,
                "allreduce_bytes": s.allreduce_bytes,
                "composite_bytes": s.composite_bytes,
            }
            if image is not None:
                images[m] = image
        if r.rank == 0:
            np.savez(out.with_suffix(".npz"), **images)
            out.with_suffix(".json").write_text(json.dumps(results))


def mpi_markdown(runs: list[MPIRun], opts: RunOptions) -> list[str]:
    """The markdown section of the MPI runs."""
    mib = 2**20
    lines = [
        "",
        "## Sort-last on MPI (one frame, mspp.mpi)",
        "",
        f"The orbit's first frame at {opts.size[0]}x{opts.size[1]}, light buffer"
        f" {opts.light_size}; ms per frame on rank 0 (mean of {opts.frames} after a warm-up),"
        " traffic per frame and rank; every sort-last image within"
        f" {TOLERANCE}/255 of the one-process image (checked; largest difference in the last"
        " column).",
        "",
        "| Method | Run | Frame ms | Pass wait ms | Allreduce ms | Read-back ms | Composite ms"
        " | Allreduces | Allreduce MiB | Composite MiB | Diff |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in runs:
        extra = (
            ("",) * 7
            if r.ranks <= 1  # one process, or one rank: nothing reduced or composited
            else (
                f"{r.wait_ms:.1f}",
                f"{r.allreduce_ms:.1f}",
                f"{r.readback_ms:.1f}",
                f"{r.composite_ms:.1f}",
                str(r.allreduces),
                f"{r.allreduce_bytes / mib:.2f}",
                f"{r.composite_bytes / mib:.2f}",
            )
        ) + ("" if r.ranks == 0 else f"{r.max_diff}/255",)
        lines.append(f"| {r.method} | {r.label} | {r.frame_ms:.1f} | " + " | ".join(extra) + " |")
    return lines


def write_mpi_csv(path: Path, runs: list[MPIRun]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        names = list(asdict(runs[0])) if runs else []
        w.writerow(names)
        for r in runs:
            w.writerow([f"{v:.4f}" if isinstance(v, float) else v for v in asdict(r).values()])


if __name__ == "__main__":
    _child(Path(sys.argv[1]), Path(sys.argv[2]))
