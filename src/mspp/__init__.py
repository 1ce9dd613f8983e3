"""mspp: interactive volume illumination with multi-slice-per-pass (MSPP) volume shadows.

The public API::

    import mspp
    vol = mspp.load("engine.nrrd")                  # or mspp.Volume(array, spacing=...)
    steps = mspp.load_series("run.nii.gz")          # 4-D file, folder, glob, 4-D array: lazy
    big = mspp.load("big.zarr", lazy=True)          # or mspp.lazy_volume(zarr/dask/xarray):
                                                    # bricks read from their chunks when drawn
    img = mspp.render(array, spacing=(1, 1, 2))     # NumPy, dask, xarray (coords: spacing)
    img = mspp.render(vol, tf="engine", method="mspp", slices_per_pass=4)   # (H, W, 4) uint8
    tf = mspp.load_tf("bone.json")                  # mspp's JSON or ParaView's colour map
    with mspp.Renderer(size=(512, 512)) as r:       # reuse GPU resources across frames
        img = r.render(vol, camera=mspp.Camera(azimuth=40))
        print(r.stats)
        plan = r.plan(vol, method="mspp-fused")     # NumPy only: inspect, pickle, replay
        img = r.execute(plan)

See ALGORITHMS.md (shipped in the docs) for what each method computes.
"""

from .arrays import as_volume
from .data import default_volume
from .errors import GLError, InputError, MsppError, MsppWarning
from .io import ReadOptions, load
from .lazy import lazy_volume
from .mesh import Ground, Mesh
from .methods import METHODS
from .plan import FramePlan
from .renderer import FrameStats, Renderer, render
from .series import Series, load_series
from .scene import (
    Camera,
    DirectionalLight,
    Illumination,
    PointLight,
    RenderSettings,
    TransferFunction,
    Volume,
)
from .tfio import load as load_tf
from .tfio import save as save_tf

__version__ = "0.1.0"


def __getattr__(name: str):
    # mspp.Viewer (the Jupyter widget) imports jupyter_rfb and ipywidgets on first use only.
    if name == "Viewer":
        from .viewer.notebook import viewer_class

        return viewer_class()
    raise AttributeError(f"module 'mspp' has no attribute {name!r}")


__all__ = [
    "METHODS",
    "Camera",
    "DirectionalLight",
    "FramePlan",
    "FrameStats",
    "GLError",
    "Ground",
    "Illumination",
    "InputError",
    "Mesh",
    "MsppError",
    "MsppWarning",
    "PointLight",
    "ReadOptions",
    "RenderSettings",
    "Renderer",
    "Series",
    "TransferFunction",
    "Volume",
    "as_volume",
    "default_volume",
    "lazy_volume",
    "load",
    "load_series",
    "load_tf",
    "render",
    "save_tf",
]
