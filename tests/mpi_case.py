"""The sort-last tests' scene, and the program they start under ``mpiexec`` (test_mpi.py).

``mpiexec -n R python tests/mpi_case.py OUT.npz METHOD...``: every rank renders the scene
with :class:`mspp.mpi.SortLastRenderer`; rank 0 saves the images and each frame's traffic.
"""

from __future__ import annotations

import sys

import numpy as np

from mspp import Camera, DirectionalLight, TransferFunction, Volume

SIZE = (48, 48)
TF = TransferFunction(
    color=((0.0, 1.0, 1.0, 1.0), (1.0, 1.0, 0.8, 0.6)),
    opacity=((0.0, 0.0), (0.3, 0.5), (1.0, 0.95)),
)
KW = dict(
    tf=TF,
    camera=Camera(azimuth=30.0, elevation=20.0),
    light=DirectionalLight(direction=(1.0, 0.2, 0.1), space="world"),
)


def scene() -> Volume:
    """32^3 voxels: an opaque block at x 4..12 (the first ranks' slabs) between the light,
    which travels along +x, and a dimmer receiver at x 20..28 (the last ranks')."""
    a = np.zeros((32, 32, 32), np.float32)  # [z][y][x]
    a[8:24, 8:24, 4:12] = 1.0
    a[6:26, 6:26, 20:28] = 0.35
    return Volume(a, window=(0.0, 1.0))


def main(out: str, methods: list[str]) -> None:
    from mspp.mpi import SortLastRenderer

    with SortLastRenderer(size=SIZE) as r:
        images, traffic = {}, {}
        for m in methods:
            image = r.render(scene(), method=m, **KW)
            s = r.mpi_stats
            if image is not None:
                images[m] = image
                traffic[m] = (s.allreduces, s.allreduce_bytes, s.composite_bytes)
        if r.rank == 0:
            np.savez(out, **images, **{f"{m}.traffic": np.array(t) for m, t in traffic.items()})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
