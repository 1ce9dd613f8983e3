"""What the light volume costs a sort-last frame: three frames of Engine with the light fixed in
the world, the first building the light volume, on every rank of an MPI launch (or in one
process without one). A benchmark, not a test.

    mpiexec -n 2 .venv/bin/python tools/mpi_light_volume.py [DATASET] [--size 256]
    .venv/bin/python tools/mpi_light_volume.py [DATASET] [--size 256]     # one process

Prints, per frame (rank 0), the wall time, whether the light volume was built and how long
that took, and under MPI the frame's allreduces, their traffic per rank and the time in
them and in reading the layers back.
"""

from __future__ import annotations

import argparse
import time

import mspp
from mspp import DirectionalLight, Renderer
from mspp.mpi import SortLastRenderer, launched


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset", nargs="?", default="../shared/datasets/engine.nrrd")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--frames", type=int, default=3)
    args = p.parse_args()
    vol = mspp.load(args.dataset)
    kw = dict(tf="engine", light=DirectionalLight(space="world"), light_volume=True)
    size = (args.size, args.size)
    mpi = launched()
    with SortLastRenderer(size=size) if mpi else Renderer(size=size) as r:
        for i in range(args.frames):
            t0 = time.perf_counter()
            r.render(vol, **kw)
            ms = (time.perf_counter() - t0) * 1e3
            if mpi and r.rank != 0:
                continue
            st = r.stats
            line = f"frame {i}: {ms:.0f} ms, light volume "
            line += f"built in {st.light_volume_ms:.0f} ms" if st.light_volume_built else "reused"
            if mpi:
                s = r.mpi_stats
                line += (
                    f"; {s.ranks} ranks, {s.allreduces} allreduces,"
                    f" {s.allreduce_bytes / 2**20:.1f} MiB a rank, {s.allreduce_ms:.0f} ms in"
                    f" allreduce, {s.readback_ms:.0f} ms reading layers back"
                )
            print(line)


if __name__ == "__main__":
    main()
