"""The sort-last tests' scene, and the program they start under ``mpiexec`` (test_mpi.py).

``mpiexec -n R python tests/mpi_case.py OUT.npz METHOD...``: every rank renders the scene
with :class:`mspp.mpi.SortLastRenderer`; rank 0 saves the images and each frame's traffic.
A METHOD ending in ``+lv`` reads the light volume (:func:`case`), rendered twice: the first
frame builds it, the second (``METHOD+lv.again``) reuses it.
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


def case(name: str) -> tuple[dict, list[str]]:
    """The keywords of a METHOD argument (``mspp-fused+lv``: fused MSPP reading the light
    volume) and the names of its frames."""
    method, _, lv = name.partition("+")
    if lv:
        return {"method": method, "light_volume": True}, [name, f"{name}.again"]
    return {"method": method}, [name]


def main(out: str, methods: list[str]) -> None:
    from mspp.mpi import SortLastRenderer

    with SortLastRenderer(size=SIZE) as r:
        images, traffic = {}, {}
        for m in methods:
            kw, frames = case(m)
            volume = scene()  # the same data for both frames of a light volume
            for name in frames:
                image = r.render(volume, **kw, **KW)
                s = r.mpi_stats
                if image is not None:
                    images[name] = image
                    built = int(r.stats.light_volume_built)
                    traffic[name] = (s.allreduces, s.allreduce_bytes, s.composite_bytes, built)
        if r.rank == 0:
            np.savez(out, **images, **{f"{m}.traffic": np.array(t) for m, t in traffic.items()})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
