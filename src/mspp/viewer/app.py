"""The ``mspp view`` window: glfw + an OpenGL 4.3 core context shared with mspp's Renderer.

Each frame: poll events (or take the next scripted ones), lay the window out (:mod:`.layout`:
the panel docked at the right, the view beside it), render the volume with
:class:`mspp.Renderer` into its own target at the view's size when the state changed (fewer
slices while a drag goes on: progressive quality), copy that target into the view rectangle
(``texelFetch``: the pixels arrive unchanged), then draw the imgui panel (:mod:`.panel`) beside
it, then swap. Render times are those of the frames rendered, interaction (preview) and still
frames apart. GL objects belong to the renderer, the viewer's blit program and imgui's OpenGL3
backend; :meth:`ViewerApp.release_all` releases them in that order.
"""

from __future__ import annotations

import ctypes
import json
import os
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import moderngl
import numpy as np

from ..errors import GLError, InputError
from ..gpu.context import REQUIRED_GL, check_context
from ..renderer import Renderer
from . import controls, cropbox
from .layout import Layout, default_window, layout
from .series import Playback
from .state import ViewerState, set_value

# imgui_bundle first: it points pyglfw at the libglfw it ships, so both share one library.
from imgui_bundle import imgui
import glfw

BLIT_VS = """#version 430
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""
BLIT_FS = """#version 430
uniform sampler2D image;
uniform ivec2 origin;  // the view's lower left corner, framebuffer pixels
out vec4 color;
void main() { color = texelFetch(image, ivec2(gl_FragCoord.xy) - origin, 0); }
"""
# The overlay layer (straight alpha, sRGB values) is blended over the view with
# SRC_ALPHA, ONE_MINUS_SRC_ALPHA into the window's 8-bit sRGB values: mspp.overlays.compose.
MARGIN_COLOUR = (0.05, 0.05, 0.06)
"""What the window shows around the view (where the view's aspect leaves room)."""

BUTTONS = {
    "left": glfw.MOUSE_BUTTON_LEFT,
    "right": glfw.MOUSE_BUTTON_RIGHT,
    "middle": glfw.MOUSE_BUTTON_MIDDLE,
}
KEY_NAMES = {
    getattr(glfw, "KEY_" + name): name
    for name in ("R", "H", "F1", "S", "P", "B", "SPACE", "LEFT", "RIGHT", "TAB", "ESCAPE", "Q")
}
HISTORY = 240
RATE_FRAMES = 10
"""The FPS shown is that of the last this many rendered frames of each kind."""


@dataclass
class Drag:
    """A mouse drag in progress: which button, the modifiers held, the last position, and the
    crop box face it moves (None: it turns the view or the light)."""

    button: str
    mods: frozenset[str]
    x: float
    y: float
    moved: bool = False
    face: int | None = None


def count_gl_objects(*roots) -> dict[str, int]:
    """Live moderngl objects reachable from ``roots`` (attributes, lists, dicts, tuples),
    counted by type: what the 500-frame test holds flat."""
    seen: set[int] = set()
    counts: dict[str, int] = {}

    def walk(obj, depth: int) -> None:
        if depth > 6 or id(obj) in seen:
            return
        seen.add(id(obj))
        kind = type(obj).__name__
        if type(obj).__module__.startswith("moderngl") and kind != "Context":
            if getattr(obj, "glo", None) not in (None, 0):
                counts[kind] = counts.get(kind, 0) + 1
            return
        if isinstance(obj, dict):
            for v in obj.values():
                walk(v, depth + 1)
        elif isinstance(obj, list | tuple | set | deque):
            for v in obj:
                walk(v, depth + 1)
        elif hasattr(obj, "__dict__") and not isinstance(obj, type | np.ndarray):
            for v in vars(obj).values():
                walk(v, depth + 1)

    for r in roots:
        walk(r, 0)
    return counts


def rss_bytes() -> int:
    """Resident set size of this process (Linux ``/proc``; 0 elsewhere)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0
    return pages * os.sysconf("SC_PAGE_SIZE")


class ViewerApp:
    """The window, its GL context, the renderer, imgui and the main loop.

    Parameters
    ----------
    state : ViewerState
        The scene to show; edited in place by mouse, keys, panel and script.
    view_size : tuple of int
        The view's requested size ``(W, H)`` (``--size``): the render size in the default
        window, and the aspect the view keeps when the window or the panel changes.
    window_size : tuple of int, optional
        The window's size (default: the view beside the panel, :func:`.layout.default_window`).
    screenshot_size : tuple of int, optional
        The size the screenshot key and button write (default: the view's size on screen).
    screenshot_dir : Path
        Where the screenshot key writes ``mspp-view-NNN.png``.
    visible : bool
        Show the window (a scripted session may run hidden).
    """

    def __init__(
        self,
        state: ViewerState,
        view_size: tuple[int, int] = (512, 512),
        *,
        window_size: tuple[int, int] | None = None,
        screenshot_size: tuple[int, int] | None = None,
        screenshot_dir: Path = Path("."),
        visible: bool = True,
        title: str = "mspp view",
    ):
        self.state = state
        self.view_size = (int(view_size[0]), int(view_size[1]))
        self.screenshot_size = screenshot_size
        self.screenshot_dir = screenshot_dir
        glfw.ERROR_REPORTING = "ignore"  # failures become one GLError line, not warnings
        if not glfw.init():
            _, why = glfw.get_error()
            why = why.decode(errors="replace") if isinstance(why, bytes) else str(why or "")
            raise GLError(
                f"cannot open a window ({why.rstrip('.') or 'glfw found no display'}): set"
                " DISPLAY, or run under xvfb-run"
            )
        self.window = None
        try:
            size = window_size or default_window(self.view_size, state.panel_width)
            self._create_window(size, visible, title)
        except BaseException:
            glfw.terminate()
            raise
        self.ctx = moderngl.create_context(require=REQUIRED_GL)
        check_context(self.ctx)
        egl_window = glfw.get_window_attrib(self.window, glfw.CONTEXT_CREATION_API)
        if egl_window == glfw.EGL_CONTEXT_API:  # the binding a series' stager shares with
            surface = glfw.get_egl_surface(self.window)
            context = glfw.get_egl_context(self.window)
            self.ctx.extra = {"egl": (glfw.get_egl_display(), surface, surface, context)}
        self.renderer = Renderer(self.view_size, ctx=self.ctx, settings=state.settings)
        self.renderer.keep_frames = 2  # preview and still frames keep their own light buffers
        self.active = self.renderer  # the one whose framebuffer the view shows
        self.preview_renderer: Renderer | None = None  # a coarse pyramid level's (previews)
        state.max_targets = self.renderer.max_targets  # the panel's and set's bound on n
        self.blit = self.ctx.program(vertex_shader=BLIT_VS, fragment_shader=BLIT_FS)
        self.blit_vao = self.ctx.vertex_array(self.blit, [])
        self.overlay_texture: moderngl.Texture | None = None
        self._overlay_key: tuple | None = None
        self.drag: Drag | None = None
        self.last_key: tuple | None = None
        self.preview = False
        self.frames_drawn = 0
        self.renders = {"interaction": 0, "still": 0}
        # milliseconds of the rendered frames (render + GPU finish), by kind, but the first;
        # idle frames that only redraw the panel are not counted
        self.render_ms: dict[str, deque[float]] = {
            "interaction": deque(maxlen=HISTORY),
            "still": deque(maxlen=HISTORY),
        }
        self.history_ms: deque[float] = deque(maxlen=HISTORY)  # both kinds, in order
        self.gpu_ms: deque[float] = deque(maxlen=HISTORY)
        self.playback = Playback(state.play_rate)
        self._player = None  # a playing series' SeriesPlayer (its next step staged)
        self.screenshot_request: tuple[Path, str, tuple[int, int] | None] | None = None
        self.screenshots_written: list[Path] = []
        self.message = ""
        self.should_close = False
        self._pointer_in = False
        self.layout = self._layout()
        self._install_callbacks()
        imgui.create_context()
        imgui.get_io().set_ini_filename("")  # no imgui.ini written beside the data
        addr = ctypes.cast(self.window, ctypes.c_void_p).value
        imgui.backends.glfw_init_for_opengl(addr, True)
        imgui.backends.opengl3_init("#version 430")
        from .panel import Panel

        self.panel = Panel(self)

    def _create_window(self, size, visible: bool, title: str) -> None:
        """The window, its context made through EGL where the display allows (a series'
        next step is then written by its reader thread through a context shared with it,
        :mod:`mspp.gpu.staging`), else through the display's own API (GLX)."""
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, REQUIRED_GL // 100)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, REQUIRED_GL % 100 // 10)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.VISIBLE, visible)
        glfw.window_hint(glfw.SCALE_TO_MONITOR, False)
        for api in (glfw.EGL_CONTEXT_API, glfw.NATIVE_CONTEXT_API):
            glfw.window_hint(glfw.CONTEXT_CREATION_API, api)
            self.window = glfw.create_window(size[0], size[1], title, None, None)
            if self.window:
                break
        if not self.window:
            raise GLError(
                f"cannot create a window with an OpenGL {REQUIRED_GL // 100}."
                f"{REQUIRED_GL % 100 // 10} core context (is the display's GLX driver Mesa"
                " or a GPU's? Debian: apt-get install libglx-mesa0 libgl1-mesa-dri)"
            )
        glfw.make_context_current(self.window)
        glfw.swap_interval(0 if not visible else 1)

    # -- layout: window pixels (glfw's cursor, imgui) and framebuffer pixels (GL) -------------

    def _layout(self) -> Layout:
        s = self.state
        return layout(
            glfw.get_window_size(self.window),
            self.view_size,
            show_panel=s.show_panel,
            collapsed=s.panel_collapsed,
            width=s.panel_width,
        )

    def _scale(self) -> tuple[float, float]:
        """Framebuffer pixels per window pixel (1 but on high-DPI displays)."""
        (w, h), (fw, fh) = self.layout.window, glfw.get_framebuffer_size(self.window)
        return fw / max(w, 1), fh / max(h, 1)

    def _gl_rect(self, rect) -> tuple[int, int, int, int]:
        """A window rectangle ``(x, y, w, h)`` (top-left origin) in framebuffer pixels with
        GL's bottom-left origin."""
        sx, sy = self._scale()
        fh = glfw.get_framebuffer_size(self.window)[1]
        x, y, w, h = rect
        x0, x1 = round(x * sx), round((x + w) * sx)
        y0, y1 = round(y * sy), round((y + h) * sy)
        return x0, fh - y1, max(x1 - x0, 1), max(y1 - y0, 1)

    def view_origin(self) -> tuple[int, int]:
        """The view's top-left corner in window pixels (a script's drags are relative to
        it)."""
        return self.layout.view[:2]

    # -- input: the glfw callbacks and the script both land here --------------------------

    def _install_callbacks(self) -> None:
        # Installed before imgui's backend, which chains to them after updating its own state.
        def on_button(_w, button, action, mods):
            name = {v: k for k, v in BUTTONS.items()}.get(button)
            if name is None:
                return
            if action == glfw.PRESS and not imgui.get_io().want_capture_mouse:
                x, y = self._cursor
                held = {"shift"} if mods & glfw.MOD_SHIFT else set()
                if mods & glfw.MOD_CONTROL:
                    held.add("ctrl")
                self.press(name, x, y, frozenset(held))
            elif action == glfw.RELEASE:
                self.release(name)

        def on_motion(_w, x, y):
            self._cursor = (x, y)
            self.move(x, y)

        def on_scroll(_w, _dx, dy):
            if not imgui.get_io().want_capture_mouse and self.layout.in_view(*self._cursor):
                self.scroll(dy)

        def on_key(_w, key, _scancode, action, _mods):
            if action == glfw.PRESS and not imgui.get_io().want_capture_keyboard:
                name = KEY_NAMES.get(key)
                if name:
                    self.key(name)

        self._cursor = (0.0, 0.0)  # the pointer's last position, window pixels
        self._callbacks = (on_button, on_motion, on_scroll, on_key)  # kept alive
        glfw.set_mouse_button_callback(self.window, on_button)
        glfw.set_cursor_pos_callback(self.window, on_motion)
        glfw.set_scroll_callback(self.window, on_scroll)
        glfw.set_key_callback(self.window, on_key)

    def pointer(self, x: float, y: float, button: str | None = None, down: bool = False) -> None:
        """Deliver a pointer event as glfw does, through imgui's backend (which hands it on to
        the viewer unless the panel takes it): the pointer moved to window pixel ``(x, y)``,
        and ``button`` went down or up there. What a script's ``pointer`` event does; the
        panel's edge, arrow and widgets answer it as they answer the mouse."""
        backends = imgui.backends
        addr = ctypes.cast(self.window, ctypes.c_void_p).value
        if not self._pointer_in:  # as when the pointer enters the focused window
            backends.glfw_window_focus_callback(addr, 1)
            backends.glfw_cursor_enter_callback(addr, 1)
            self._pointer_in = True
        backends.glfw_cursor_pos_callback(addr, float(x), float(y))
        if button is not None:
            if button not in BUTTONS:
                raise InputError(f"unknown mouse button {button!r}; use left, right or middle")
            action = glfw.PRESS if down else glfw.RELEASE
            backends.glfw_mouse_button_callback(addr, BUTTONS[button], action, 0)

    def press(self, button: str, x: float, y: float, mods: frozenset[str] = frozenset()) -> None:
        """Start a drag at window pixel ``(x, y)`` (in the view; elsewhere nothing happens):
        left orbits (or, on a handle of the crop box widget, moves that face), right or
        middle pans, shift + left moves the light."""
        if button not in BUTTONS:
            raise InputError(f"unknown mouse button {button!r}; use left, right or middle")
        if not self.layout.in_view(x, y):
            return
        face = None
        if button == "left" and not mods and self.state.show_crop_box:
            vx, vy = self.view_origin()
            face = cropbox.pick(*self._crop_view(), x - vx, y - vy)
        self.drag = Drag(button, frozenset(mods), float(x), float(y), face=face)

    def _crop_view(self) -> tuple:
        """The crop and what places it on the screen: the arguments of :mod:`.cropbox`, in
        view pixels (window pixels less the view's origin)."""
        s = self.state
        return s.settings.crop, s.camera, s.volume.extents, self.layout.view[2:]

    def move(self, x: float, y: float) -> None:
        """The pointer moved to ``(x, y)`` window pixels."""
        d = self.drag
        if d is None:
            return
        dx, dy = x - d.x, y - d.y
        d.x, d.y = float(x), float(y)
        if dx == 0 and dy == 0:
            return
        d.moved = True
        s = self.state
        if d.face is not None:
            crop, camera, extents, size = self._crop_view()
            set_value(s, "crop", cropbox.drag_face(crop, d.face, dx, dy, camera, extents, size))
        else:
            controls.drag(s, d.button, d.mods, dx, dy, self.layout.view[3])

    def release(self, button: str) -> None:
        """End the drag of ``button``."""
        if self.drag is not None and self.drag.button == button:
            self.drag = None

    def scroll(self, steps: float) -> None:
        """Zoom by wheel ``steps`` (positive: in)."""
        s = self.state
        s.camera = controls.zoom(s.camera, steps, s.volume.extents)

    def key(self, name: str) -> None:
        """A key press (see the help overlay)."""
        s = self.state
        if name == "R":
            s.reset_view()
        elif name in ("H", "F1"):
            s.show_help = not s.show_help
        elif name == "B":
            s.show_crop_box = not s.show_crop_box
        elif name == "TAB":
            s.show_panel = not s.show_panel
        elif name in ("S", "P"):
            self.request_screenshot(self.next_screenshot_path(), "volume", self.screenshot_size)
        elif name == "SPACE":
            s.playing = not s.playing
        elif name == "LEFT":
            s.step_frame(-1)
        elif name == "RIGHT":
            s.step_frame(1)
        elif name in ("ESCAPE", "Q"):
            self.close()
        else:
            raise InputError(f"unknown key {name!r}")

    def set(self, name: str, value) -> None:
        """Set a panel value (:func:`.state.set_value`)."""
        set_value(self.state, name, value)

    def resize(self, w: int, h: int) -> None:
        """Resize the window to ``w`` x ``h`` pixels (the view refits beside the panel)."""
        glfw.set_window_size(self.window, int(w), int(h))

    def close(self) -> None:
        """Leave the main loop after this frame."""
        self.should_close = True

    # -- screenshots and statistics --------------------------------------------------------

    def next_screenshot_path(self) -> Path:
        """``mspp-view-NNN.png`` in the screenshot folder, the first name not taken."""
        k = 0
        while (p := self.screenshot_dir / f"mspp-view-{k:03d}.png").exists():
            k += 1
        return p

    def request_screenshot(
        self, path: Path, what: str = "volume", size: tuple[int, int] | None = None
    ) -> None:
        """Write a PNG to ``path`` after the next full-quality frame: ``volume``, the view
        without the panel (at ``size``, default the view's own, rendered again offscreen
        when that differs or the background is transparent), or ``window``, the whole
        window with the panel (at its own size)."""
        if what not in ("volume", "window"):
            raise InputError(f"screenshot what must be volume or window, got {what!r}")
        if size is not None:
            if what != "volume":
                raise InputError("a screenshot of the window has the window's size: drop size")
            w, h = (int(v) for v in size)
            if not (1 <= w <= 16384 and 1 <= h <= 16384):
                raise InputError(f"screenshot size must be 1..16384 on each side, got {size}")
            size = (w, h)
        self.screenshot_request = (Path(path), what, size)

    @property
    def screenshot_pending(self) -> bool:
        """Whether a requested screenshot is still to be written."""
        return self.screenshot_request is not None

    def _grab(self, rect) -> np.ndarray:
        """The window's pixels in ``rect`` (window pixels), row 0 at the top."""
        x, y, w, h = self._gl_rect(rect)
        data = self.ctx.screen.read(viewport=(x, y, w, h), components=3, alignment=1)
        # moderngl selects GL_COLOR_ATTACHMENT0 as read buffer, which the default framebuffer
        # refuses (GL_INVALID_OPERATION) while reading its back buffer all the same: clear it.
        _ = self.ctx.error
        return np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1].copy()

    def _offscreen_shot(self, size: tuple[int, int]) -> np.ndarray:
        """The still frame at ``size`` rendered offscreen (RGBA: transparent when the
        settings say so); the view is rendered again on the next frame."""
        s = self.state
        image = self.renderer.render(
            s.frame_volume(False), size=size, **s.render_kwargs(False, size)
        )
        self.active = self.renderer
        self.last_key = None  # the renderer's target now holds this image
        if s.overlays:  # the screenshot shows what the view shows
            from ..overlays import compose

            image = compose(image, s.overlay_layer(size))
        return image

    def _save(self, image: np.ndarray, path: Path) -> None:
        from ..output import save_image

        save_image(image, path)
        self.screenshots_written.append(path)
        self.message = f"wrote {path}"

    def rates(self) -> dict[str, tuple[float, float] | None]:
        """``(FPS, ms)`` of the last :data:`RATE_FRAMES` rendered frames of each kind
        (``interaction``: while a drag goes on; ``still``: full quality), None before any."""
        out: dict[str, tuple[float, float] | None] = {}
        for kind, ms in self.render_ms.items():
            recent = list(ms)[-RATE_FRAMES:]
            mean = float(np.mean(recent)) if recent else None
            out[kind] = None if mean is None else (1000.0 / max(mean, 1e-3), mean)
        return out

    def stats_dict(self) -> dict:
        """GL objects owned by the renderer and the viewer, RSS, frames drawn and rendered,
        the layout, the last frame's statistics."""
        st = self.renderer.stats
        stager = self.renderer._stager or None  # made by a player only
        lay = self.layout
        return {
            "gl_objects": count_gl_objects(self.renderer),
            "viewer_gl_objects": count_gl_objects(self.blit, self.blit_vao, self.overlay_texture),
            "rss_bytes": rss_bytes(),
            "frames_drawn": self.frames_drawn,
            "renders": sum(self.renders.values()),
            "rendered": dict(self.renders),
            "levels_drawn": dict(self.state.levels_drawn),
            "layout": {
                "window": list(lay.window),
                "view": list(lay.view),
                "panel": None if lay.panel is None else list(lay.panel),
            },
            "frame": self.state.frame,
            "play": {
                "rate": self.state.play_rate,
                "steps_per_second": self.playback.steps_per_second(),
                "behind": self.playback.behind,
                # steps drawn from a texture the series' reader wrote (None: cannot share)
                "staged": None if stager is None else stager.taken_steps,
            },
            "crop": list(self.state.settings.crop),
            "clip_planes": [list(p) for p in self.state.settings.clip_planes],
            "camera": {
                "azimuth": self.state.camera.azimuth,
                "elevation": self.state.camera.elevation,
            },
            "last": None
            if st is None
            else {
                "method": st.method,
                "slices": st.slices,
                "passes": st.passes,
                "draw_calls": st.draw_calls,
                "size": list(st.size),
            },
        }

    def write_stats(self, path: Path) -> None:
        """Write :meth:`stats_dict` as JSON."""
        Path(path).write_text(json.dumps(self.stats_dict(), indent=1))

    # -- the loop ----------------------------------------------------------------------------

    def frame(self) -> None:
        """Draw one frame: lay out, render the volume if the state changed, blit, panel,
        swap."""
        s = self.state
        fw, fh = glfw.get_framebuffer_size(self.window)
        if fw == 0 or fh == 0:  # minimised
            return
        self.layout = self._layout()
        vx, vy, w, h = self._gl_rect(self.layout.view)
        # a drag in the view, or of the panel's edge (the view's size follows it): preview;
        # so is a playing series whose full-quality frames cannot keep up with its rate
        playing = s.playing and len(s.frames) > 1
        dragging = (self.drag is not None and self.drag.moved) or self.panel.resizing
        preview = dragging or (playing and self.playback.behind)
        self.preview = preview
        key = (*s.render_key(preview), (w, h))
        if key != self.last_key:
            t0 = time.perf_counter()
            kwargs = s.render_kwargs(preview, (w, h))
            kwargs["transparent"] = False  # the window shows the opaque image
            r = self.active = self._frame_renderer(preview)
            r.render(s.frame_volume(preview), size=(w, h), readback=False, **kwargs)
            self.ctx.finish()  # the frame's cost, not its submission's
            ms = (time.perf_counter() - t0) * 1e3
            kind = "interaction" if preview else "still"
            if sum(self.renders.values()):  # the first frame compiles and uploads: not a rate
                self.render_ms[kind].append(ms)
                self.history_ms.append(ms)
                self.playback.rendered(ms, preview)
            self.renders[kind] += 1
            self.last_key = key
            if np.isfinite(r.stats.gpu_ms):
                self.gpu_ms.append(r.stats.gpu_ms)
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, fw, fh)
        self.ctx.clear(*MARGIN_COLOUR)
        self.ctx.viewport = (vx, vy, w, h)
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        self.active.framebuffer.color_attachments[0].use(0)
        self.blit["image"] = 0
        self.blit["origin"] = (vx, vy)
        self.blit_vao.render(moderngl.TRIANGLES, vertices=3)
        if s.overlays:
            self._draw_overlays((w, h))
        self.ctx.viewport = (0, 0, fw, fh)
        # a screenshot waits for the end of a drag; a series playing behind its rate shows
        # interaction-quality frames all along, so its volume shot is a still frame rendered
        # offscreen and its window shot what the window shows
        req = self.screenshot_request
        if req is not None and not dragging and req[1] == "volume":
            size, shown = req[2], (w, h)
            if (size or shown) != shown or s.settings.transparent or preview:
                image = self._offscreen_shot(size or shown)
                if not s.settings.transparent:  # opaque: RGB, as the window's pixels are
                    image = image[..., :3]
            else:
                image = self._grab(self.layout.view)
            self._save(image, req[0])
            self.screenshot_request = None
        imgui.backends.opengl3_new_frame()
        imgui.backends.glfw_new_frame()
        imgui.new_frame()
        if s.show_crop_box:
            self._draw_crop_box()
        self.panel.draw()
        imgui.render()
        imgui.backends.opengl3_render_draw_data(imgui.get_draw_data())
        req = self.screenshot_request
        if req is not None and not dragging:
            self._save(self._grab((0, 0, *self.layout.window)), req[0])
            self.screenshot_request = None
        glfw.swap_buffers(self.window)
        self.frames_drawn += 1

    def _draw_overlays(self, size: tuple[int, int]) -> None:
        """Blend the overlay layer (:mod:`mspp.overlays`) over the view, drawn again only when
        what it shows changes (:meth:`.state.ViewerState.overlay_key`)."""
        s = self.state
        key = s.overlay_key(size)
        tex = self.overlay_texture
        if tex is None or tex.size != size:
            if tex is not None:
                tex.release()
            self.overlay_texture = tex = self.ctx.texture(size, 4)
            self._overlay_key = None
        if key != self._overlay_key:
            tex.write(np.ascontiguousarray(s.overlay_layer(size)[::-1]))  # GL rows bottom up
            self._overlay_key = key
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        tex.use(0)
        self.blit_vao.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.disable(moderngl.BLEND)

    def _draw_crop_box(self) -> None:
        """The crop box widget over the view (clipped to it): its edges, and a handle on each
        face, the one dragged or under the pointer highlighted."""
        dl = imgui.get_background_draw_list()
        vx, vy, vw, vh = self.layout.view
        dl.push_clip_rect(imgui.ImVec2(vx, vy), imgui.ImVec2(vx + vw, vy + vh))
        view = self._crop_view()
        line = imgui.IM_COL32(255, 210, 80, 220)
        for (x0, y0), (x1, y1) in cropbox.edges(*view):
            dl.add_line(imgui.ImVec2(vx + x0, vy + y0), imgui.ImVec2(vx + x1, vy + y1), line, 1.5)
        active = self.drag.face if self.drag is not None else None
        if active is None and not imgui.get_io().want_capture_mouse:
            x, y = glfw.get_cursor_pos(self.window)
            active = cropbox.pick(*view, x - vx, y - vy)
        px, front = cropbox.handles(*view)
        for f in range(6):
            if front[f]:
                hot = f == active
                colour = imgui.IM_COL32(255, 120, 40, 255) if hot else line
                centre = imgui.ImVec2(vx + px[f][0], vy + px[f][1])
                dl.add_circle_filled(centre, 7.0 if hot else 5.0, colour)
                dl.add_circle(centre, 7.0 if hot else 5.0, imgui.IM_COL32(0, 0, 0, 200))
        dl.pop_clip_rect()

    def _advance_playback(self, scripted: bool) -> None:
        s = self.state
        pb = self.playback
        if not s.playing or len(s.frames) < 2:
            pb.stop()
            self._stop_playing()
            return
        pb.rate = s.play_rate
        now = time.perf_counter()
        if scripted or pb.due(now):
            s.step_frame(1)
            pb.stepped(now)
            if hasattr(s.frames, "player") and not s.previews and self.renderer.stager():
                if self._player is None:  # the next step read and staged meanwhile
                    self._player = s.frames.player(self.renderer)
                self._player.step(s.frame)
            elif hasattr(s.frames, "prefetch"):  # a lazy series: read the next step meanwhile
                s.frames.prefetch(s.frame + 1)

    def _stop_playing(self) -> None:
        """The series' player stopped: its reader, and the renderer's spare texture."""
        if self._player is not None:
            self._player.stop()
            self._player = None

    def run(self, script: list | None = None) -> None:
        """The main loop, until the window closes (or the script ends)."""
        from .script import play

        self.state.check_settings()  # the command line's slices per pass, now the GPU is known
        player = None if script is None else play(script, self)
        while not self.should_close and not glfw.window_should_close(self.window):
            if player is None:
                glfw.wait_events_timeout(0.05) if self._idle() else glfw.poll_events()
            else:
                glfw.poll_events()
                try:
                    next(player)
                except StopIteration:
                    break
            self._advance_playback(player is not None)
            if self.should_close:
                break
            self.frame()

    def _frame_renderer(self, preview: bool) -> Renderer:
        """The renderer of a frame: a coarse pyramid level's interaction frames have their
        own on the same context (its volume stays resident beside the full one's, so neither
        is uploaded again when the drag starts or ends)."""
        if not (preview and self.state.previews):
            return self.renderer
        if self.preview_renderer is None:
            self.preview_renderer = Renderer(
                self.view_size, ctx=self.ctx, settings=self.state.settings
            )
        return self.preview_renderer

    def _idle(self) -> bool:
        """Nothing to animate: wait for events instead of spinning (the panel still redraws
        at 20 Hz, and the full-quality frame after a drag is drawn on the next wake-up)."""
        return self.drag is None and not self.state.playing and self.last_key is not None

    def release_all(self) -> None:
        """Free the renderer's and the viewer's GL objects, imgui, the window."""
        if self.window is None:
            return
        imgui.backends.opengl3_shutdown()
        imgui.backends.glfw_shutdown()
        imgui.destroy_context()
        self._stop_playing()
        if self.preview_renderer is not None:
            self.preview_renderer.release()
        self.renderer.release()
        self.blit_vao.release()
        self.blit.release()
        if self.overlay_texture is not None:
            self.overlay_texture.release()
        self.ctx.release()
        glfw.destroy_window(self.window)
        glfw.terminate()
        self.window = None
