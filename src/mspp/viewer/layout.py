"""The ``mspp view`` window's layout as pure arithmetic: the panel docked at the right edge,
the view beside it keeping the requested image's aspect.

The window is the view's requested size (``--size``) plus the panel's width, at least
:data:`MIN_WINDOW_HEIGHT` high, so that the panel does not cover the volume. When the window is
resized, or the panel resized, collapsed (to its title bar, :data:`COLLAPSED_WIDTH` wide) or
hidden (TAB), the view is the largest rectangle of the requested aspect that fits in what the
panel leaves, centred there. Everything here is in window pixels, top-left origin (what glfw's
cursor and imgui use); the app scales to framebuffer pixels for GL. No GL, no GUI: the tests
check the geometry directly.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "COLLAPSED_WIDTH",
    "MIN_WINDOW_HEIGHT",
    "PANEL_MAX",
    "PANEL_MIN",
    "PANEL_WIDTH",
    "Layout",
    "default_window",
    "layout",
]

PANEL_WIDTH = 400
"""The panel's width at start (window pixels): every label of the panel fits beside its
widget at imgui's default font."""
PANEL_MIN, PANEL_MAX = 320, 900
"""The widths a user may drag the panel's left edge to."""
COLLAPSED_WIDTH = 120
"""The panel's width collapsed to its title bar."""
MIN_WINDOW_HEIGHT = 480
"""The default window is at least this high, so that a small view still leaves the panel room
(the view is then centred in the column beside it)."""

Rect = tuple[int, int, int, int]
"""``(x, y, w, h)`` in window pixels, top-left origin."""


@dataclass(frozen=True)
class Layout:
    """Where the view and the panel lie in a window of ``window`` ``(W, H)`` pixels.

    Attributes
    ----------
    window : (int, int)
        The window's size.
    view : Rect
        The rectangle the volume is drawn in (its size is the render size).
    panel : Rect or None
        The panel's rectangle (None: hidden).
    """

    window: tuple[int, int]
    view: Rect
    panel: Rect | None

    def in_view(self, x: float, y: float) -> bool:
        """Whether window pixel ``(x, y)`` lies in the view."""
        vx, vy, vw, vh = self.view
        return vx <= x < vx + vw and vy <= y < vy + vh


def default_window(view_size: tuple[int, int], panel_width: int = PANEL_WIDTH) -> tuple[int, int]:
    """The window that shows a view of ``view_size`` ``(W, H)`` beside the panel."""
    w, h = (int(v) for v in view_size)
    return w + int(panel_width), max(h, MIN_WINDOW_HEIGHT)


def panel_width(show: bool, collapsed: bool, width: int, window_width: int) -> int:
    """The width the panel takes: 0 hidden, :data:`COLLAPSED_WIDTH` collapsed, else ``width``
    within :data:`PANEL_MIN`..:data:`PANEL_MAX` and leaving the view at least one pixel."""
    if not show:
        return 0
    if collapsed:
        return min(COLLAPSED_WIDTH, max(window_width - 1, 0))
    return max(min(int(width), PANEL_MAX, window_width - 1), min(PANEL_MIN, window_width - 1), 0)


def layout(
    window: tuple[int, int],
    view_size: tuple[int, int],
    *,
    show_panel: bool = True,
    collapsed: bool = False,
    width: int = PANEL_WIDTH,
) -> Layout:
    """The view and panel rectangles in ``window`` for a requested view of ``view_size``.

    The panel takes the right edge, the full height; the view is the largest rectangle of
    ``view_size``'s aspect in the rest, centred (at least 1 x 1 pixel).
    """
    ww, wh = (max(int(v), 1) for v in window)
    rw, rh = (max(int(v), 1) for v in view_size)
    pw = panel_width(show_panel, collapsed, width, ww)
    free_w = ww - pw
    scale = min(free_w / rw, wh / rh)
    vw = max(1, min(free_w, round(rw * scale)))
    vh = max(1, min(wh, round(rh * scale)))
    view = ((free_w - vw) // 2, (wh - vh) // 2, vw, vh)
    panel = (free_w, 0, pw, wh) if pw > 0 else None
    return Layout((ww, wh), view, panel)
