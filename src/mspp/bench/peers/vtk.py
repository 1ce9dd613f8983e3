"""VTK as a peer: ``vtkGPUVolumeRayCastMapper`` on the same volume, transfer function, image
size, camera orbit, light and sample spacing as mspp, with VTK's volumetric shadows and without.

How the scene is translated (ALGORITHMS.md §1-2 on the mspp side):

- Geometry: mspp's box is centred at the origin, its largest side 1, texture coordinates
  covering it cell-centred. The VTK image gets spacing ``extent / dims`` and an origin half a
  voxel inside the box, so the voxel centres coincide.
- Transfer function: mspp's 256-entry table (linear RGB, opacity per reference step
  ``d0 = 1/max(dims)``) becomes 256 colour and opacity points over the value window, and
  ``SetScalarOpacityUnitDistance(d0)`` makes VTK correct the opacities for its step as mspp does.
  VTK composites the values it is given and writes them unconverted, so it gets linear colours
  and a linear background and its 8-bit image is converted to sRGB afterwards, as mspp converts.
- Sampling: ``SetSampleDistance`` = the spacing of ``N`` view-aligned slices across the box
  (what mspp's view-aligned method steps), automatic sample-distance adjustment off, one ray per
  pixel.
- Light: one directional scene light travelling along mspp's ``wl`` (the automatic headlight
  is off). Shadows on: ``ShadeOn``, ``SetVolumetricScatteringBlending(1.0)`` (VTK's blending
  coefficient is then exactly 1: the volumetric model only, no gradient shading),
  ``SetGlobalIlluminationReach(1.0)`` (shadow rays through the whole box),
  ``SetScatteringAnisotropy(0.0)`` (isotropic: mspp has no phase function, and VTK's isotropic
  phase is 1), diffuse ``1 - ka`` and ambient ``ka``, so a sample gets
  ``c * (1 - ka) * T + ka``: mspp's ``c * (ka + (1 - ka) * T)`` except that VTK's ambient
  term is not tinted by the sample colour. Shadows off: ``ShadeOff``, the sample's own colour,
  as mspp unshadowed.

Offscreen: VTK wheels since 9.4 pick the OpenGL window at run time. Where ``vtkEGLRenderWindow``
exists (Linux wheels) it is created directly, so no X server is tried; elsewhere a
``vtkRenderWindow`` with ``SetOffScreenRendering(1)``. GPU time comes from
``vtkOpenGLRenderTimer`` (GL timestamp queries) around ``Render()``; wall time adds the read-back.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import partial

import numpy as np

from ...geometry import view_aligned_stack
from ...renderer import Renderer
from ...scene import Camera, DirectionalLight, srgb_to_linear
from ..cases import Case
from ..report import PeerResult
from ..runner import Advance, BenchScene, Measurement, RunOptions
from .common import (
    importable,
    not_installed,
    image_agreement,
    interleave,
    linear8_to_srgb8,
    side_by_side,
)

__all__ = [
    "MSPP_CASES",
    "RUNS_PER_VIEW",
    "VTKRenderer",
    "available",
    "image_agreement",
    "require",
    "run_peer",
]

NAME = "vtk"
LABEL = "VTK vtkGPUVolumeRayCastMapper"

MSPP_CASES = (
    Case("half-angle", "half-angle"),
    Case("MSPP n=4", "mspp", 4),
    Case("fused n=16", "mspp-fused", 16),
)
"""The mspp cases measured beside VTK (each with shadows on and off)."""

RUNS_PER_VIEW = 2 * (len(MSPP_CASES) + 1)
"""Frames per view of the orbit: every case and VTK, shadows off and on (progress bars)."""


def available() -> bool:
    """Whether the ``vtk`` package can be imported."""
    return importable("vtkmodules.vtkRenderingCore")


def require() -> None:
    """Raise a one-line :class:`MsppError` naming the extra when VTK is not installed."""
    if not available():
        raise not_installed("vtk", "the vtk package")


def _render_window():
    from vtkmodules import vtkRenderingOpenGL2

    egl = getattr(vtkRenderingOpenGL2, "vtkEGLRenderWindow", None)
    if egl is not None:
        return egl()
    from vtkmodules.vtkRenderingCore import vtkRenderWindow

    return vtkRenderWindow()


class VTKRenderer:
    """One offscreen VTK render window with a GPU ray-cast volume, reused across frames.

    Parameters
    ----------
    size : tuple of int
        Image size ``(W, H)``.
    background : tuple of float
        sRGB background.
    """

    def __init__(self, size: tuple[int, int], background: Sequence[float]):
        import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401  (the OpenGL volume mapper)
        from vtkmodules.vtkCommonCore import vtkUnsignedCharArray
        from vtkmodules.vtkRenderingCore import vtkLight, vtkRenderer, vtkVolume, vtkVolumeProperty
        from vtkmodules.vtkRenderingOpenGL2 import vtkOpenGLRenderTimer
        from vtkmodules.vtkRenderingVolume import vtkGPUVolumeRayCastMapper

        self.size = size
        self.window = _render_window()
        self.window.SetOffScreenRendering(1)
        self.window.SetSize(*size)
        self.renderer = vtkRenderer()
        self.renderer.SetBackground(*srgb_to_linear(background))
        self.renderer.AutomaticLightCreationOff()
        self.window.AddRenderer(self.renderer)
        self.light = vtkLight()
        self.light.SetLightTypeToSceneLight()
        self.light.SetPositional(0)
        self.renderer.AddLight(self.light)
        self.mapper = vtkGPUVolumeRayCastMapper()
        self.mapper.SetAutoAdjustSampleDistances(0)
        self.mapper.SetLockSampleDistanceToInputSpacing(0)
        self.mapper.SetImageSampleDistance(1.0)
        self.mapper.SetUseJittering(0)
        self.property = vtkVolumeProperty()
        self.property.SetInterpolationTypeToLinear()
        self.property.SetSpecular(0.0)
        self.property.SetScatteringAnisotropy(0.0)
        self.actor = vtkVolume()
        self.actor.SetMapper(self.mapper)
        self.actor.SetProperty(self.property)
        self.renderer.AddVolume(self.actor)
        self._pixels = vtkUnsignedCharArray()
        self._timer = vtkOpenGLRenderTimer()
        self._rendered = False
        self.gpu_ms = float("nan")
        self.wall_ms = float("nan")
        self._extents = np.ones(3)

    @property
    def gl_description(self) -> str:
        """``renderer / version`` of VTK's OpenGL context (after the first frame)."""
        text = self.window.ReportCapabilities() if self._rendered else ""
        found = {}
        for line in text.splitlines():
            key, _, value = line.partition(":")
            found[key.strip()] = value.strip()
        from vtkmodules.vtkCommonCore import vtkVersion

        gl = f"{found.get('OpenGL renderer string', '?')} / OpenGL"
        gl += f" {found.get('OpenGL version string', '?')}"
        return f"{gl} (VTK {vtkVersion.GetVTKVersion()}, {type(self.window).__name__})"

    def set_scene(self, scene: BenchScene) -> None:
        """Upload ``scene``'s volume and translate its transfer function."""
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
        from vtkmodules.vtkRenderingCore import vtkColorTransferFunction

        vol = scene.volume
        nx, ny, nz = vol.dims
        ext = vol.extents
        spacing = ext / np.array([nx, ny, nz], dtype=np.float64)
        image = vtkImageData()
        image.SetDimensions(nx, ny, nz)
        image.SetSpacing(*spacing)
        image.SetOrigin(*(-ext / 2 + spacing / 2))
        data = np.ascontiguousarray(vol.data)  # [z][y][x]: x fastest, VTK's point order
        image.GetPointData().SetScalars(numpy_to_vtk(data.ravel(), deep=True))
        lo, hi = vol.effective_window
        lut = scene.tf.lut()
        color, opacity = vtkColorTransferFunction(), vtkPiecewiseFunction()
        for i, (r, g, b, a) in enumerate(lut.astype(np.float64)):
            v = lo + (hi - lo) * i / (len(lut) - 1)
            color.AddRGBPoint(v, r, g, b)
            opacity.AddPoint(v, a)
        self.property.SetColor(color)
        self.property.SetScalarOpacity(opacity)
        self.property.SetScalarOpacityUnitDistance(vol.reference_step)
        self.mapper.SetInputData(image)
        self._image = image  # keep the data alive
        self._extents = ext

    def render(
        self, camera: Camera, light: DirectionalLight, shadows: bool, slices: int
    ) -> np.ndarray:
        """Render one frame; :attr:`gpu_ms` and :attr:`wall_ms` hold its times.

        Returns
        -------
        numpy.ndarray
            ``(H, W, 4)`` uint8 sRGB image, row 0 at the top.
        """
        ext = self._extents
        wv = camera.view_direction()
        wl = light.world_direction(camera)
        self.mapper.SetSampleDistance(float(view_aligned_stack(wv, ext, slices).spacing))
        p = self.property
        if shadows:
            p.ShadeOn()
            p.SetAmbient(light.ambient)
            p.SetDiffuse(1.0 - light.ambient)
            self.mapper.SetVolumetricScatteringBlending(1.0)
            self.mapper.SetGlobalIlluminationReach(1.0)
        else:
            p.ShadeOff()
            self.mapper.SetVolumetricScatteringBlending(0.0)
        lc = srgb_to_linear(light.color)
        self.light.SetColor(*lc)
        self.light.SetFocalPoint(0.0, 0.0, 0.0)
        self.light.SetPosition(*(-wl))
        c = self.renderer.GetActiveCamera()
        b = camera.basis()
        c.SetFocalPoint(*camera.target)
        c.SetPosition(*camera.eye(ext))
        c.SetViewUp(*b[1])
        c.SetViewAngle(camera.fov)
        if camera.projection == "orthographic":
            c.ParallelProjectionOn()
            c.SetParallelScale(camera.resolved_distance(ext) * np.tan(np.radians(camera.fov) / 2))
        else:
            c.ParallelProjectionOff()
        self.renderer.ResetCameraClippingRange()
        w, h = self.size
        t0 = time.perf_counter()
        timed = self._rendered  # the timer needs the context VTK creates in its first Render()
        if timed:
            self.window.MakeCurrent()
            self._timer.Reset()
            self._timer.Start()
        self.window.Render()
        if timed:
            self.window.MakeCurrent()
            self._timer.Stop()
        self.window.GetRGBACharPixelData(0, 0, w - 1, h - 1, 0, self._pixels)
        self.wall_ms = (time.perf_counter() - t0) * 1e3
        self.gpu_ms = (
            self._timer.GetElapsedMilliseconds() if timed and self._timer.Ready() else float("nan")
        )
        self._rendered = True
        from vtkmodules.util.numpy_support import vtk_to_numpy

        return linear8_to_srgb8(vtk_to_numpy(self._pixels).reshape(h, w, 4)[::-1])

    def release(self) -> None:
        """Free the window (and its OpenGL context)."""
        if self.window is not None:
            self._timer.ReleaseGraphicsResources()
            self.window.Finalize()
            self.window = None


def _name(label: str) -> str:
    return "VTK" if label == LABEL else f"mspp {label}"


def _frame(vtk_r: VTKRenderer, light: DirectionalLight, n: int, view: Camera, shadows: bool):
    img = vtk_r.render(view, light, shadows, n)
    return img, vtk_r.gpu_ms, vtk_r.wall_ms


def run_peer(
    r: Renderer,
    scenes: Sequence[BenchScene],
    slices: Sequence[int],
    opts: RunOptions,
    out_stem,
    advance: Advance | None = None,
) -> PeerResult:
    """Measure VTK and mspp (:data:`MSPP_CASES`) shadowed and unshadowed, interleaved frame by
    frame over the same orbit, and save the first view of each side by side.

    Parameters
    ----------
    r : Renderer
        mspp's renderer (its context is made current around each of its frames, since VTK's
        context is current after each VTK frame).
    scenes : sequence of BenchScene
        The datasets.
    slices : sequence of int
        Slice counts (VTK: the matching sample spacing).
    opts : RunOptions
        Image size, frames and warm-up (as the tables).
    out_stem : pathlib.Path
        Path stem for the side-by-side images: ``{stem}-vtk-{dataset}.png``.
    advance : callable, optional
        Progress callback, once per frame.
    """
    vtk_r = VTKRenderer(opts.size, opts.background)
    measurements: list[Measurement] = []
    notes: list[str] = []
    images_out = []
    try:
        for scene in scenes:
            vtk_r.set_scene(scene)
            for n in slices:
                frame = partial(_frame, vtk_r, scene.light, n)
                run = interleave(
                    r, scene, n, opts, MSPP_CASES, frame, LABEL, (False, True), advance, NAME
                )
                first = run.first
                measurements += run.measurements(scene, NAME, n, MSPP_CASES, NAME, LABEL)
                for shadows in (True, False):
                    agree = image_agreement(
                        first[(LABEL, shadows)], first[("MSPP n=4", shadows)], opts.background
                    )
                    notes.append(
                        f"{scene.name}, N={n}, shadows {'on' if shadows else 'off'}, first view:"
                        f" VTK vs mspp MSPP n=4 differ by {agree['mean_abs']:.1f}/255 on average,"
                        f" {100 * agree['far']:.1f} % of pixels by more than 32/255 in some"
                        f" channel; covered areas overlap {100 * agree['iou']:.1f} % (IoU)"
                    )
                if n == max(slices):
                    path = out_stem.with_name(f"{out_stem.name}-vtk-{scene.name.lower()}.png")
                    tiles = [
                        (f"{_name(k)}, shadows {'on' if on else 'off'}", first[k, on])
                        for on in (True, False)
                        for k in (LABEL, "MSPP n=4")
                    ]
                    side_by_side(tiles, 2, path, f"{scene.name}, N={n}, first view of the orbit")
                    images_out.append(path)
        gl = vtk_r.gl_description
    except BaseException:
        vtk_r.release()
        raise
    notes.insert(
        0,
        "VTK: vtkGPUVolumeRayCastMapper, shadows on = ShadeOn + VolumetricScatteringBlending 1.0"
        " + GlobalIlluminationReach 1.0 + ScatteringAnisotropy 0 (diffuse 1-ka, ambient ka);"
        " off = ShadeOff; sample distance = spacing of N view-aligned slices; GPU time from"
        " vtkOpenGLRenderTimer around Render(); mspp and VTK frames interleaved",
    )
    return PeerResult(
        name=NAME,
        title="Against VTK (vtkGPUVolumeRayCastMapper), same scene, same run",
        gl=gl,
        measurements=measurements,
        notes=notes,
        images=images_out,
        release=vtk_r.release,
    )
