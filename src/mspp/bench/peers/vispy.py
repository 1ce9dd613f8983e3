"""vispy as a peer: its ``Volume`` visual (napari's volume renderer), ray casting with the
``translucent`` method, on the same volume, transfer function, image size, camera orbit and sample
spacing as mspp. vispy has no shadows, so it is set beside mspp's unshadowed frames.

How the scene is translated (ALGORITHMS.md §1-3 on the mspp side):

- Geometry: vispy's volume lives in voxel coordinates (voxel ``i`` centred at ``i``, the box from
  ``-0.5`` to ``dims - 0.5``, texture coordinates cell-centred, as mspp's); an ``STTransform``
  scales a voxel to ``extent / dims`` and moves the box's centre to the origin, so the voxel
  centres coincide with mspp's.
- Camera: a vispy camera whose scene transform is mspp's own projection times view matrix
  (:meth:`mspp.Camera.projection_matrix`, :meth:`~mspp.Camera.view_matrix`), followed by the
  mapping of clip space onto the view box that vispy's own perspective camera uses. Same
  framing by construction, perspective or orthographic.
- Values: the raw data in a float texture (``r32f``, scaled on the GPU), ``clim`` = mspp's value
  window, so a sample is windowed after trilinear interpolation, as in mspp.
- Transfer function: mspp's 256-entry table as a vispy ``Colormap`` of 256 colours (entry ``i`` at
  ``s = i / 255``, linear interpolation), in linear RGB.
- Sampling: vispy steps ``relative_step_size`` in voxel units along each ray, from the box's
  front face; it is set so the step equals the spacing of ``N`` view-aligned slices (mspp's
  view-aligned step, ALGORITHMS.md §3) along the central ray. vispy does not correct opacity
  for its step, so the colormap's opacities are corrected beforehand:
  ``alpha = 1 - (1 - alpha0)^(d / d0)``, ``d0 = 1 / max(dims)`` (§1). Both change with the view
  (the spacing is the box's depth along the view over ``N``), so they are set every frame.
- Compositing: vispy's ``translucent`` is front-to-back emission-absorption (it stops a ray at
  accumulated opacity 0.99); its output is blended over the background with the accumulated
  opacity, i.e. ``C + (1 - A) * background`` as mspp's. It composites the values it is given in
  an 8-bit target, so it gets linear colours and a linear background and its image is converted
  to sRGB afterwards, as the VTK peer's is.

Headless: vispy's EGL app backend calls ``eglGetDisplay(EGL_DEFAULT_DISPLAY)``, which with no X
server fails on Mesa ("Could not initialize"; vispy issues #1718 and #2221 are this). With
``EGL_PLATFORM=surfaceless`` Mesa gives a display without a window system, on which vispy's
pbuffer surface and ``SceneCanvas.render()`` (an offscreen framebuffer) work; the bench sets it
around vispy's backend import when the environment does not set it. vispy uploads 3-D textures
through PyOpenGL, which it needs for volumes.

Timing: wall time of ``SceneCanvas.render()`` (its offscreen framebuffer, the draw and the
read-back) after the frame's step and colormap are set. vispy has no timer of its own; the GPU time
is a ``GL_TIME_ELAPSED`` query issued through PyOpenGL on vispy's context around that call.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from functools import cache, partial

import numpy as np

from ...errors import MsppError
from ...geometry import view_aligned_stack
from ...renderer import Renderer
from ...scene import Camera, srgb_to_linear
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
    silhouette_box,
)

__all__ = ["MSPP_CASES", "RUNS_PER_VIEW", "VispyRenderer", "available", "require", "run_peer"]

NAME = "vispy"
LABEL = "vispy Volume (translucent)"

MSPP_CASES = (
    Case("view-aligned", "view-aligned", shadows=False),
    Case("half-angle", "half-angle", shadows=False),
    Case("MSPP n=4", "mspp", 4, shadows=False),
    Case("fused n=16", "mspp-fused", 16, shadows=False),
)
"""The mspp cases measured beside vispy, all unshadowed (vispy has no shadows)."""

RUNS_PER_VIEW = len(MSPP_CASES) + 1
"""Frames per view of the orbit: every case and vispy (progress bars)."""

COMPARED = "view-aligned"
"""The mspp case the image comparison sets vispy against: the same steps along the central ray."""


def available() -> bool:
    """Whether vispy and PyOpenGL (vispy's way to 3-D textures) can be imported."""
    return importable("vispy", "OpenGL.GL")


def require() -> None:
    """Raise a one-line :class:`MsppError` naming the extra when vispy is not installed."""
    if not available():
        raise not_installed("vispy", "the vispy and PyOpenGL packages")


def use_egl() -> None:
    """Select vispy's EGL app backend, on Mesa's surfaceless platform unless the environment
    names one; raise a one-line :class:`MsppError` saying what failed."""
    import vispy

    chosen = "EGL_PLATFORM" in os.environ
    if not chosen:
        os.environ["EGL_PLATFORM"] = "surfaceless"
    try:
        vispy.use(app="egl")
    except RuntimeError as exc:
        platform = os.environ["EGL_PLATFORM"]
        why = " ".join(str(exc).split())
        raise MsppError(
            f"vispy cannot render headless here: its EGL backend failed on EGL_PLATFORM="
            f"{platform} ({why})"
        ) from None
    finally:
        if not chosen:  # the display exists now; leave the environment as it was
            os.environ.pop("EGL_PLATFORM", None)


@cache
def _matrix_camera_class():
    from vispy.scene.cameras import BaseCamera
    from vispy.visuals.transforms import ChainTransform, MatrixTransform, STTransform

    class MatrixCamera(BaseCamera):
        """A vispy camera whose scene transform is a given clip-from-world matrix (column
        vectors, OpenGL conventions), mapped onto the view box as vispy's cameras map theirs."""

        def __init__(self) -> None:
            self._clip_from_world = np.eye(4)
            super().__init__(interactive=False)

        def set_matrix(self, m: np.ndarray) -> None:
            self._clip_from_world = np.asarray(m, dtype=np.float64)
            self.view_changed()

        def viewbox_resize_event(self, event) -> None:
            self.view_changed()

        def _update_transform(self) -> None:
            if self._viewbox is None:
                return
            w, h = self._viewbox.size
            to_box = STTransform()
            to_box.set_mapping([[-1, 1], [1, -1]], [[0, 0], [w, h]])
            # vispy's transforms multiply row vectors: the transpose of mspp's matrix
            clip = MatrixTransform(self._clip_from_world.T)
            self._set_scene_transform(ChainTransform([to_box, clip]))

    return MatrixCamera


class VispyRenderer:
    """One offscreen vispy ``SceneCanvas`` with a ``Volume`` visual, reused across frames.

    Parameters
    ----------
    size : tuple of int
        Image size ``(W, H)``.
    background : tuple of float
        sRGB background.
    """

    def __init__(self, size: tuple[int, int], background: Sequence[float]):
        use_egl()
        from vispy import scene

        self.size = tuple(size)
        bg = (*srgb_to_linear(background), 1.0)
        self.canvas = scene.SceneCanvas(size=self.size, show=False, bgcolor=bg)
        self.view = self.canvas.central_widget.add_view()
        self.camera = _matrix_camera_class()()
        self.view.camera = self.camera
        self.visual = None
        self._lut = np.zeros((256, 4), np.float32)
        self._reference = 1.0
        self._extents = np.ones(3)
        self._per_voxel = np.ones(3)
        self._query = None
        self.gpu_ms = float("nan")
        self.wall_ms = float("nan")
        self.step = float("nan")

    @property
    def gl_description(self) -> str:
        """``renderer / version`` of vispy's context (vispy and PyOpenGL versions, backend)."""
        import OpenGL
        import vispy
        from vispy.gloo import gl

        self.canvas.set_current()
        renderer = gl.glGetParameter(gl.GL_RENDERER)
        version = gl.glGetParameter(gl.GL_VERSION)
        return (
            f"{renderer} / OpenGL {version} (vispy {vispy.__version__}, EGL app backend,"
            f" PyOpenGL {OpenGL.__version__})"
        )

    def set_scene(self, scene: BenchScene) -> None:
        """Upload ``scene``'s volume; its transfer function is set per frame (:meth:`render`)."""
        from vispy.scene.visuals import Volume
        from vispy.visuals.transforms import STTransform

        vol = scene.volume
        if self.visual is not None:
            self.visual.parent = None
        ext = vol.extents
        self._per_voxel = ext / np.asarray(vol.dims, dtype=np.float64)
        self._extents = ext
        self._reference = vol.reference_step
        self._lut = scene.tf.lut()
        self.visual = Volume(
            np.ascontiguousarray(vol.data, dtype=np.float32),  # [z][y][x], x fastest: vispy's
            parent=self.view.scene,
            method="translucent",
            clim=vol.effective_window,
            cmap=self._colormap(1.0),
            interpolation="linear",
            texture_format="r32f",
        )
        self.visual.transform = STTransform(
            scale=self._per_voxel, translate=-ext / 2 + self._per_voxel / 2
        )

    def _colormap(self, exponent: float):
        from vispy.color import Colormap

        lut = self._lut.astype(np.float64)
        lut[:, 3] = 1.0 - (1.0 - np.clip(lut[:, 3], 0.0, 1.0)) ** exponent
        return Colormap(lut)

    def render(self, camera: Camera, slices: int) -> np.ndarray:
        """Render one frame; :attr:`gpu_ms`, :attr:`wall_ms` and :attr:`step` (world units)
        hold its times and sample step.

        Returns
        -------
        numpy.ndarray
            ``(H, W, 4)`` uint8 sRGB image, row 0 at the top.
        """
        ext = self._extents
        wv = camera.view_direction()
        d = float(view_aligned_stack(wv, ext, slices).spacing)
        # voxel units along the central ray: a step of d world units there
        self.visual.relative_step_size = d * float(np.linalg.norm(wv / self._per_voxel))
        self.visual.cmap = self._colormap(d / self._reference)
        self.step = d
        w, h = self.size
        self.camera.set_matrix(camera.projection_matrix(ext, w / h) @ camera.view_matrix(ext))
        t0 = time.perf_counter()
        self._begin_query()
        rgba = self.canvas.render(alpha=True)
        self.gpu_ms = self._end_query()
        self.wall_ms = (time.perf_counter() - t0) * 1e3
        return linear8_to_srgb8(rgba)

    def _begin_query(self) -> None:
        from OpenGL import GL

        self.canvas.set_current()
        if self._query is None:
            self._query = int(np.asarray(GL.glGenQueries(1)).ravel()[0])
        GL.glBeginQuery(GL.GL_TIME_ELAPSED, self._query)

    def _end_query(self) -> float:
        from OpenGL import GL

        self.canvas.set_current()
        GL.glEndQuery(GL.GL_TIME_ELAPSED)
        ns = GL.glGetQueryObjectui64v(self._query, GL.GL_QUERY_RESULT)
        return float(ns) * 1e-6

    def release(self) -> None:
        """Free the canvas (and its OpenGL context)."""
        if self.canvas is not None:
            if self._query is not None:
                from OpenGL import GL

                self.canvas.set_current()
                GL.glDeleteQueries(1, [self._query])
            self.canvas.close()
            self.canvas = None


def _frame(vr: VispyRenderer, n: int, view: Camera, shadows: bool):
    img = vr.render(view, n)
    return img, vr.gpu_ms, vr.wall_ms


def _name(label: str) -> str:
    return "vispy" if label == LABEL else f"mspp {label}"


def run_peer(
    r: Renderer,
    scenes: Sequence[BenchScene],
    slices: Sequence[int],
    opts: RunOptions,
    out_stem,
    advance: Advance | None = None,
) -> PeerResult:
    """Measure vispy and mspp's unshadowed cases (:data:`MSPP_CASES`), interleaved frame by frame
    over the same orbit; compare the first view's images and save them side by side.

    Parameters are those of :func:`mspp.bench.peers.vtk.run_peer`; the image is
    ``{stem}-vispy-{dataset}.png``.
    """
    vr = VispyRenderer(opts.size, opts.background)
    measurements: list[Measurement] = []
    notes: list[str] = []
    images_out = []
    try:
        for scene in scenes:
            vr.set_scene(scene)
            for n in slices:
                frame = partial(_frame, vr, n)
                run = interleave(
                    r, scene, n, opts, MSPP_CASES, frame, LABEL, (False,), advance, NAME
                )
                measurements += run.measurements(scene, NAME, n, MSPP_CASES, NAME, LABEL)
                first = {label: img for (label, _), img in run.first.items()}
                notes.append(_agreement_note(scene.name, n, first, opts.background))
                if n == max(slices):
                    path = out_stem.with_name(f"{out_stem.name}-vispy-{scene.name.lower()}.png")
                    tiles = [(_name(k), first[k]) for k in (LABEL, *(c.label for c in MSPP_CASES))]
                    title = f"{scene.name}, N={n}, first view of the orbit, no shadows"
                    side_by_side(tiles, 3, path, title)
                    images_out.append(path)
        gl = vr.gl_description
    except BaseException:
        vr.release()
        raise
    notes.insert(
        0,
        "vispy: scene.visuals.Volume, method translucent, linear interpolation, r32f texture with"
        " clim = the value window; relative_step_size = the spacing of N view-aligned slices"
        " along the central ray, colormap opacities corrected for it; camera = mspp's"
        " projection x view matrix; EGL app backend on EGL_PLATFORM=surfaceless,"
        " SceneCanvas.render(); GPU time from a GL_TIME_ELAPSED query (PyOpenGL) around it;"
        " mspp's frames unshadowed, interleaved with vispy's",
    )
    return PeerResult(
        name=NAME,
        title="Against vispy (napari's volume renderer), same scene, no shadows, same run",
        gl=gl,
        measurements=measurements,
        notes=notes,
        images=images_out,
        release=vr.release,
    )


def _agreement_note(dataset: str, n: int, first: dict, background) -> str:
    a, b = first[LABEL], first[COMPARED]
    agree = image_agreement(a, b, background)
    boxes = []
    for img in (a, b):
        try:
            boxes.append(silhouette_box(img, background))
        except ValueError:
            boxes.append(None)
    if None in boxes:
        where = "one image is all background"
    else:
        shift = max(abs(x - y) for x, y in zip(*boxes, strict=True))
        where = f"silhouette boxes (rows, columns) {boxes[0]} and {boxes[1]}, {shift} px apart"
    return (
        f"{dataset}, N={n}, first view: vispy vs mspp {COMPARED} differ by"
        f" {agree['mean_abs']:.1f}/255 on average, {100 * agree['far']:.1f} % of pixels by more"
        f" than 32/255 in some channel; covered areas overlap {100 * agree['iou']:.1f} % (IoU);"
        f" {where}"
    )
