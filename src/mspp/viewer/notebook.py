"""``mspp.Viewer``: the volume as a Jupyter widget (a jupyter_rfb remote frame buffer).

Frames are rendered offscreen through EGL by :class:`mspp.Renderer` and sent to the browser
as images; pointer drags orbit (shift: move the light, right button: pan), the wheel zooms,
a few ipywidgets (:data:`CONTROLS`: method, shadows, light volume, translucency) change the
scene, each made from its setting's declaration (:mod:`mspp.settings`: a dropdown for a choice,
a checkbox for a bool, a slider for a number, a colour picker for a colour). The state is the
window viewer's :class:`.state.ViewerState` and the mouse arithmetic its :mod:`.controls`.

``display(viewer)`` gives the live widget and, beside it in the same output, the current frame
as a PNG (``image/png``), which a saved notebook keeps: nbconvert, GitHub and a notebook
opened without the kernel show that picture where the widget cannot run (as pyvista's static
fallback does). :meth:`Viewer.screenshot` returns the image as an array; jupyter_rfb's own
``snapshot()`` is not overridden.
jupyter_rfb and ipywidgets are imported when the class is first asked for
(``pip install "mspp[notebook]"``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import cache

from ..errors import InputError
from ..overlays import OVERLAYS, compose, parse_overlays
from ..renderer import Renderer, check_size
from ..scene import Camera, DirectionalLight, Illumination, RenderSettings, TransferFunction
from ..arrays import as_volume
from ..windows import choose_window
from . import controls
from ..settings import Setting
from .series import Playback
from .state import DECLARED, ViewerState, get_value, set_value

BUTTON_NAMES = {1: "left", 2: "right", 3: "middle"}

CONTROLS = ("method", "shadows", "light_volume", "translucency")
"""The declared settings the widget's controls change, in order (their ``set`` names)."""


def control(spec: Setting, value):
    """An ipywidget for a declared setting showing ``value``, chosen by the setting's kind,
    and the function that turns the widget's value into the setting's."""
    import ipywidgets as w

    label = spec.ui_label
    if spec.kind == "choice":
        options = list(spec.choice_list())
        return w.Dropdown(options=options, value=value, description=label), str
    if spec.kind == "bool":
        return w.Checkbox(value=value, description=label), bool
    if spec.kind == "colour":
        rgb = "#" + "".join(f"{round(255 * x):02x}" for x in value)
        return w.ColorPicker(value=rgb, description=label), _hex_colour
    bounds = spec.ui_range()
    if spec.kind not in ("int", "float") or bounds is None:
        raise TypeError(f"no notebook control for the setting {spec.name!r} ({spec.kind})")
    lo, hi = bounds
    if spec.kind == "int":
        return w.IntSlider(value=value, min=lo, max=hi, description=label), int
    slider = w.FloatSlider(value=value, min=lo, max=hi, step=(hi - lo) / 20, description=label)
    return slider, float


def _png(image) -> str:
    """An RGBA uint8 image as a PNG, base64 text (a notebook's ``image/png`` output)."""
    import base64
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(image).save(out, format="PNG")
    return base64.b64encode(out.getvalue()).decode("ascii")


def _hex_colour(text: str) -> tuple[float, float, float]:
    """``#rrggbb`` -> sRGB in [0, 1]."""
    return tuple(int(text[k : k + 2], 16) / 255 for k in (1, 3, 5))  # type: ignore[return-value]


def _frames(volume, spacing):
    """The widget's frames: ``[volume]`` (:func:`mspp.arrays.as_volume`), or a time series
    (a :class:`mspp.series.Series`, or a 4-D array: :func:`mspp.load_series`)."""
    from ..series import Series, load_series

    if isinstance(volume, Series) or len(getattr(volume, "shape", ())) == 4:
        return load_series(volume, spacing=spacing)
    return [as_volume(volume, spacing)]


@cache
def viewer_class() -> type:
    """The widget class (built on first use so that ``import mspp`` needs no jupyter_rfb)."""
    try:
        from jupyter_rfb import RemoteFrameBuffer
    except ImportError:
        raise InputError(
            'mspp.Viewer needs jupyter_rfb and ipywidgets: pip install "mspp[notebook]"'
        ) from None

    class Viewer(RemoteFrameBuffer):
        """A volume in a Jupyter notebook, rendered offscreen with MSPP shadows.

        Parameters
        ----------
        volume : Volume, numpy.ndarray, dask array, xarray.DataArray or Series
            The data, as :func:`mspp.render` takes it (:func:`mspp.arrays.as_volume`), or a
            time series: a :class:`mspp.series.Series` (:func:`mspp.load_series`) or a 4-D
            array, read a step at a time; :meth:`play` plays it, ``set("frame", k)`` shows
            step ``k``.
        tf : TransferFunction or str, optional
            Transfer function, preset or matplotlib colour-map name (default ``grayscale``).
        window : (lo, hi) or str, optional
            The value window, chosen as :func:`mspp.render` chooses it (default: the volume's
            own, else an imported function's data range, else ``auto``).
        spacing : (sx, sy, sz), optional
            The voxel size, replacing the volume's (or the coordinates').
        camera, light, illumination : optional
            The scene, as for :meth:`mspp.Renderer.render`.
        size : tuple of int
            Frame size ``(W, H)`` in pixels until the browser reports the widget's size.
        settings : RenderSettings, optional
            Method, slices, shadows, ...
        overlays : sequence of str or str
            The overlays drawn over the frame (:mod:`mspp.overlays`: ``colorbar``, ``scale``,
            ``axes``; a comma list, or ``()`` / ``"none"`` for none); default all, as in
            ``mspp view``. ``set("overlays", ...)`` changes them; screenshots show them.
        preview : Volume or array, optional
            A coarse level of the same volume (an OME-Zarr level, ``mspp.load(store,
            level=k)``): frames drawn while a drag goes on come from it, still frames from
            ``volume`` (:meth:`mspp.viewer.state.ViewerState.frame_volume`).

        Examples
        --------
        >>> v = mspp.Viewer(mspp.default_volume(), tf="ct-bone")   # doctest: +SKIP
        >>> v.show()                 # the frame with its controls, in a notebook cell
        >>> display(v)               # the frame alone (a saved notebook keeps it as a PNG)
        >>> image = v.screenshot()   # (H, W, 4) uint8
        """

        renderer: Renderer | None = None  # before __init__ runs: close() may see it
        _player = None  # likewise
        preview_renderer: Renderer | None = None  # a coarse pyramid level's frames
        _ready = False  # jupyter_rfb's __init__ has run (the widget exists)

        def __init__(
            self,
            volume,
            *,
            tf: TransferFunction | str | None = None,
            window=None,
            spacing=None,
            camera: Camera | None = None,
            light: DirectionalLight | None = None,
            illumination: Illumination | None = None,
            size: tuple[int, int] = (512, 512),
            settings: RenderSettings | None = None,
            overlays: Sequence[str] | str = OVERLAYS,
            preview=None,
            **kwargs,
        ):
            # Everything the user gives is checked before the widget exists: a bad argument
            # raises one InputError and leaves no half-made widget behind.
            w, h = check_size(size)
            if isinstance(tf, str) or tf is None:
                tf = TransferFunction.preset(tf or "grayscale")
            camera = camera or Camera()
            frames = _frames(volume, spacing)  # a volume, or a time series read lazily
            volume = frames[0]
            volume = volume.with_window(choose_window(volume, window, tf))
            frames = [volume] if len(frames) == 1 else frames.with_window(volume.window)
            previews = []
            if preview is not None:  # a coarse level: the same box, the full volume's window
                previews = [as_volume(preview).with_window(volume.effective_window)]
            state = ViewerState(
                previews=previews,
                frames=frames,
                tf=tf,
                camera=camera,
                light=light or DirectionalLight(),
                illumination=illumination or Illumination(),
                settings=settings or RenderSettings(),
                home=camera,
                overlays=parse_overlays(overlays),
            )
            kwargs.setdefault("css_width", f"{w}px")
            kwargs.setdefault("css_height", f"{h}px")
            super().__init__(**kwargs)
            self._ready = True
            self.state = state
            self.frame_size = (w, h)
            self._drag: tuple[str, frozenset[str], float, float] | None = None
            self._controls = None
            self._still: tuple[tuple, object] | None = None  # (render key, image)
            self.playback = Playback()
            # while a series plays (mspp.series.SeriesPlayer): the next step is written into
            # the renderer's spare texture by the series' reader, drawn from it when it is
            # the step shown next (else uploaded: a jump, a bricked or lazy volume)
            self._player = None
            self._renderer()  # the GPU's colour attachments bound the slices per pass

        # -- rendering ---------------------------------------------------------------------

        def render_frame(self, preview: bool = False, size=None, transparent: bool = False):
            """Render the current state: ``(H, W, 4)`` uint8 (fewer slices when ``preview``;
            at ``size``, default the widget's; the background left out when
            ``transparent``), with the state's overlays."""
            s = self.state
            size = self.frame_size if size is None else check_size(size)
            kwargs = s.render_kwargs(preview, size)
            kwargs["transparent"] = transparent
            renderer = self._renderer()
            if preview and s.previews:  # its own renderer: both volumes stay resident
                if self.preview_renderer is None:
                    self.preview_renderer = Renderer(size, ctx=renderer.ctx, settings=s.settings)
                renderer = self.preview_renderer
            image = renderer.render(s.frame_volume(preview), size=size, **kwargs)
            if s.overlays:
                image = compose(image, s.overlay_layer(size))
            return image

        def _renderer(self) -> Renderer:
            """The renderer (made again after :meth:`close`); the state learns its GPU's
            colour attachments."""
            if self.renderer is None:
                self.renderer = Renderer(self.frame_size, settings=self.state.settings)
                self.renderer.keep_frames = 2  # preview and still frames: their own buffers
                self.state.max_targets = self.renderer.max_targets
            return self.renderer

        def get_frame(self):
            """jupyter_rfb's draw hook: preview quality while a drag goes on, or while a
            playing series' full-quality frames cannot keep up with its rate; a playing series
            advances when its next step is due and asks for the next draw, its step after that
            read and written into the renderer's spare texture meanwhile
            (:class:`mspp.series.SeriesPlayer`)."""
            s, pb = self.state, self.playback
            playing = s.playing and len(s.frames) > 1
            if playing:
                pb.rate = s.play_rate
                now = time.perf_counter()
                if pb.due(now):
                    s.step_frame(1)
                    pb.stepped(now)
                    if hasattr(s.frames, "player"):  # the next step read and staged meanwhile
                        if self._player is None:
                            self._player = s.frames.player(self._renderer())
                        self._player.step(s.frame)
                self.request_draw()  # the frontend asks again once this frame is shown
            else:
                pb.stop()
                self._stop_playing()
            if self._drag is not None or (playing and pb.behind):
                return self.render_frame(preview=True)
            return self._still_frame()

        def _stop_playing(self) -> None:
            """The series' player stopped: its reader, and the renderer's spare texture."""
            if self._player is not None:
                self._player.stop()
                self._player = None

        def play(self, rate: float | None = None) -> None:
            """Play the time series at ``rate`` steps per second (default: the last rate,
            first 10); :attr:`steps_per_second` says how fast it goes."""
            if rate is not None:
                self.set("play_rate", rate)
            self.set("playing", True)

        def pause(self) -> None:
            """Stop playing (the step shown stays)."""
            self.set("playing", False)

        @property
        def steps_per_second(self) -> float | None:
            """The steps shown per second while playing (None before two)."""
            return self.playback.steps_per_second()

        def _still_frame(self):
            """The full-quality frame of the current state at the widget's size (rendered
            once per state: the draw hook and the static PNG share it)."""
            key = (*self.state.render_key(False), self.state.overlay_key(self.frame_size))
            if self._still is None or self._still[0] != key:
                t0 = time.perf_counter()
                self._still = (key, self.render_frame(preview=False))
                self.playback.rendered((time.perf_counter() - t0) * 1e3, preview=False)
            return self._still[1]

        def screenshot(self, size=None, transparent: bool | None = None):
            """The image the widget shows, at full quality: ``(H, W, 4)`` uint8.

            Parameters
            ----------
            size : (W, H), optional
                Render at this size instead of the widget's.
            transparent : bool, optional
                Leave the background out (alpha: the volume's opacity,
                :attr:`mspp.RenderSettings.transparent`); default: the settings' value.
            """
            if transparent is None:
                transparent = self.state.settings.transparent
            if size is None and not transparent:
                return self._still_frame().copy()
            return self.render_frame(preview=False, size=size, transparent=transparent)

        def _repr_mimebundle_(self, **kwargs):
            """The widget, and the current frame as a PNG beside it for a saved notebook (a
            viewer without the kernel shows the picture)."""
            bundle = super()._repr_mimebundle_(**kwargs)
            data = bundle[0] if isinstance(bundle, tuple) else bundle
            if isinstance(data, dict) and self._ready:
                data["image/png"] = _png(self._still_frame())
            return bundle

        def set(self, name: str, value) -> None:
            """Change a scene value (:data:`mspp.viewer.state.SETTERS`) and redraw."""
            set_value(self.state, name, value)
            self.request_draw()

        # -- events ------------------------------------------------------------------------

        def handle_event(self, event: dict) -> None:
            """Pointer drags orbit / pan / move the light, the wheel zooms, resize resizes."""
            kind = event.get("event_type", event.get("type"))
            s = self.state
            if kind == "resize":
                ratio = float(event.get("pixel_ratio", event.get("ratio", 1.0)))
                w = max(1, round(event["width"] * ratio))
                h = max(1, round(event["height"] * ratio))
                self.frame_size = (w, h)
            elif kind == "pointer_down":
                button = BUTTON_NAMES.get(int(event.get("button", 1)), "left")
                mods = frozenset(m.lower() for m in event.get("modifiers", ()))
                self._drag = (button, mods, float(event["x"]), float(event["y"]))
                return
            elif kind == "pointer_move" and self._drag is not None:
                button, mods, x0, y0 = self._drag
                x, y = float(event["x"]), float(event["y"])
                dx, dy = x - x0, y - y0
                self._drag = (button, mods, x, y)
                controls.drag(s, button, mods, dx, dy, self.frame_size[1])
            elif kind == "pointer_up":
                self._drag = None
            elif kind == "wheel":
                s.camera = controls.zoom(
                    s.camera, -float(event.get("dy", 0)) / 100, s.volume.extents
                )
            else:
                return
            self.request_draw()

        # -- controls ----------------------------------------------------------------------

        @property
        def controls(self):
            """ipywidgets for the :data:`CONTROLS` settings, bound to this viewer."""
            if self._controls is None:
                import ipywidgets as w

                children = []
                for name in CONTROLS:
                    widget, convert = control(DECLARED[name][1], get_value(self.state, name))

                    def changed(change, name=name, convert=convert):
                        self.set(name, convert(change["new"]))

                    widget.observe(changed, names="value")
                    children.append(widget)
                self._controls = w.VBox(children)
            return self._controls

        def show(self):
            """The frame beside its controls (display it in a cell)."""
            import ipywidgets as w

            return w.HBox([self, self.controls])

        def close(self, *args, **kwargs) -> None:
            """Close the widget and free the renderer's GL resources."""
            self._stop_playing()
            if self.preview_renderer is not None:
                self.preview_renderer.release()
                self.preview_renderer = None
            if self.renderer is not None:
                self.renderer.release()
                self.renderer = None
            if self._ready:  # else there is no widget (its arguments were refused)
                super().close(*args, **kwargs)

    Viewer.__module__ = "mspp"
    return Viewer
