"""The transfer-function editor: opacity points over the data's histogram, colour points on a
gradient bar, load / save JSON.

Edits are pure functions on :class:`mspp.TransferFunction` (:func:`add_opacity`,
:func:`move_opacity`, :func:`delete_opacity` and the colour equivalents), tested without a
window; :func:`draw` is the imgui widget that calls them.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from .. import tfio
from ..errors import MsppError
from ..info import histogram
from ..scene import TransferFunction, Volume

PICK_RADIUS = 6.0  # pixels
GAP = 1e-3  # points keep this far apart in s, so s stays increasing


def _insert(points: tuple, point: tuple) -> tuple:
    s = point[0]
    if any(abs(p[0] - s) < GAP for p in points):
        return points
    return tuple(sorted((*points, point), key=lambda p: p[0]))


def _move(points: tuple, i: int, point: tuple) -> tuple:
    lo = points[i - 1][0] + GAP if i > 0 else 0.0
    hi = points[i + 1][0] - GAP if i < len(points) - 1 else 1.0
    s = float(np.clip(point[0], lo, hi))
    return (*points[:i], (s, *point[1:]), *points[i + 1 :])


def add_opacity(tf: TransferFunction, s: float, a: float) -> TransferFunction:
    """``tf`` with an opacity point ``(s, a)`` (clipped to [0, 1]) added."""
    p = (float(np.clip(s, 0, 1)), float(np.clip(a, 0, 1)))
    return replace(tf, opacity=_insert(tf.opacity, p), name="custom")


def move_opacity(tf: TransferFunction, i: int, s: float, a: float) -> TransferFunction:
    """``tf`` with opacity point ``i`` moved to ``(s, a)``, kept between its neighbours."""
    p = (float(s), float(np.clip(a, 0, 1)))
    return replace(tf, opacity=_move(tf.opacity, i, p), name="custom")


def delete_opacity(tf: TransferFunction, i: int) -> TransferFunction:
    """``tf`` without opacity point ``i`` (the last two points stay)."""
    if len(tf.opacity) <= 2:
        return tf
    return replace(tf, opacity=tf.opacity[:i] + tf.opacity[i + 1 :], name="custom")


def add_color(tf: TransferFunction, s: float) -> TransferFunction:
    """``tf`` with a colour point at ``s``, coloured as the function is there."""
    s = float(np.clip(s, 0, 1))
    cs = [p[0] for p in tf.color]
    rgb = [float(np.interp(s, cs, [p[k] for p in tf.color])) for k in (1, 2, 3)]
    return replace(tf, color=_insert(tf.color, (s, *rgb)), name="custom")


def move_color(tf: TransferFunction, i: int, s: float, rgb=None) -> TransferFunction:
    """``tf`` with colour point ``i`` moved to ``s`` (and recoloured to ``rgb``)."""
    rgb = tuple(tf.color[i][1:]) if rgb is None else tuple(float(x) for x in rgb)
    return replace(tf, color=_move(tf.color, i, (float(s), *rgb)), name="custom")


def delete_color(tf: TransferFunction, i: int) -> TransferFunction:
    """``tf`` without colour point ``i`` (the last two points stay)."""
    if len(tf.color) <= 2:
        return tf
    return replace(tf, color=tf.color[:i] + tf.color[i + 1 :], name="custom")


def window_histogram(volume: Volume, bins: int = 128) -> np.ndarray:
    """log(1 + count) of the values inside the value window, scaled to [0, 1]: the editor's
    backdrop, ``s`` = 0 at the window's low end."""
    lo, hi = volume.effective_window
    counts, edges = histogram(volume, 4 * bins)
    centres = 0.5 * (edges[:-1] + edges[1:])
    s = (centres - lo) / (hi - lo)
    keep = (s >= 0) & (s <= 1)
    binned = np.zeros(bins)
    np.add.at(binned, np.minimum((s[keep] * bins).astype(int), bins - 1), counts[keep])
    h = np.log1p(binned)
    return (h / h.max() if h.max() > 0 else h).astype(np.float32)


class TFEditor:
    """The imgui widget; holds only what a drag needs between frames."""

    def __init__(self) -> None:
        self.dragging: tuple[str, int] | None = None
        self.path = "tf.json"
        self.selected_color = 0
        self._hist_key = None
        self._hist: np.ndarray | None = None

    def _histogram(self, volume: Volume) -> np.ndarray:
        key = (id(volume.data), volume.effective_window)
        if key != self._hist_key:
            self._hist, self._hist_key = window_histogram(volume), key
        return self._hist

    def draw(self, tf: TransferFunction, volume: Volume) -> tuple[TransferFunction, str]:
        """Draw the editor; returns the (possibly edited) function and a status message."""
        from imgui_bundle import imgui

        msg = ""
        width = max(imgui.get_content_region_avail().x, 100.0)
        height = 110.0
        p0 = imgui.get_cursor_screen_pos()
        x0, y0 = p0.x, p0.y
        imgui.invisible_button("tf-canvas", imgui.ImVec2(width, height))
        hovered, active = imgui.is_item_hovered(), imgui.is_item_active()
        dl = imgui.get_window_draw_list()
        dl.add_rect_filled(
            imgui.ImVec2(x0, y0),
            imgui.ImVec2(x0 + width, y0 + height),
            imgui.IM_COL32(30, 30, 30, 255),
        )
        hist = self._histogram(volume)
        bw = width / len(hist)
        for k, v in enumerate(hist):
            if v > 0:
                dl.add_rect_filled(
                    imgui.ImVec2(x0 + k * bw, y0 + height * (1 - v)),
                    imgui.ImVec2(x0 + (k + 1) * bw, y0 + height),
                    imgui.IM_COL32(90, 90, 110, 255),
                )

        def to_px(s, a):
            return x0 + s * width, y0 + (1 - a) * height

        pts = [to_px(s, a) for s, a in tf.opacity]
        for (xa, ya), (xb, yb) in itertools.pairwise(pts):
            dl.add_line(
                imgui.ImVec2(xa, ya), imgui.ImVec2(xb, yb), imgui.IM_COL32(240, 240, 240, 255), 2.0
            )
        for x, y in pts:
            dl.add_circle_filled(imgui.ImVec2(x, y), 4.0, imgui.IM_COL32(255, 200, 60, 255))
        mouse = imgui.get_mouse_pos()
        ms = float(np.clip((mouse.x - x0) / width, 0, 1))
        ma = float(np.clip(1 - (mouse.y - y0) / height, 0, 1))
        near = [
            i for i, (x, y) in enumerate(pts) if np.hypot(x - mouse.x, y - mouse.y) < PICK_RADIUS
        ]
        if hovered and imgui.is_mouse_clicked(0):
            if near:
                self.dragging = ("opacity", near[0])
            else:
                tf = add_opacity(tf, ms, ma)
        if hovered and imgui.is_mouse_clicked(1) and near:
            tf = delete_opacity(tf, near[0])
        if self.dragging and active and imgui.is_mouse_down(0):
            tf = move_opacity(tf, self.dragging[1], ms, ma)
        elif not imgui.is_mouse_down(0):
            self.dragging = None
        grey = imgui.get_style_color_vec4(imgui.Col_.text_disabled)
        imgui.push_style_color(imgui.Col_.text, grey)
        imgui.text_wrapped("click: add point, drag: move, right click: delete")
        imgui.pop_style_color()

        # colour bar and its points
        p1 = imgui.get_cursor_screen_pos()
        bar_h = 16.0
        c = np.asarray(tf.color)
        ss = np.linspace(0, 1, 64)
        bar = np.stack([np.interp(ss, c[:, 0], c[:, k]) for k in (1, 2, 3)], axis=1)  # sRGB
        for k in range(64):
            r, g, b = (int(255 * x) for x in bar[k])
            dl.add_rect_filled(
                imgui.ImVec2(p1.x + k * width / 64, p1.y),
                imgui.ImVec2(p1.x + (k + 1) * width / 64, p1.y + bar_h),
                imgui.IM_COL32(r, g, b, 255),
            )
        for i, (s, *_rgb) in enumerate(tf.color):
            col = imgui.IM_COL32(255, 255, 0, 255) if i == self.selected_color else 0xFFFFFFFF
            dl.add_line(
                imgui.ImVec2(p1.x + s * width, p1.y),
                imgui.ImVec2(p1.x + s * width, p1.y + bar_h),
                col,
                2.0,
            )
        imgui.dummy(imgui.ImVec2(width, bar_h))
        i = min(self.selected_color, len(tf.color) - 1)
        _, i = imgui.slider_int("colour point", i, 0, len(tf.color) - 1)
        self.selected_color = i
        s, *rgb = tf.color[i]
        c1, s = imgui.slider_float("position", s, 0.0, 1.0)
        c2, rgb = imgui.color_edit3("colour", list(rgb))
        if c1 or c2:
            tf = move_color(tf, i, s, rgb)
        if imgui.button("add colour"):
            tf = add_color(tf, 0.5 * (tf.color[i][0] + tf.color[min(i + 1, len(tf.color) - 1)][0]))
        imgui.same_line()
        if imgui.button("delete colour"):
            tf = delete_color(tf, i)
            self.selected_color = max(0, i - 1)

        _, self.path = imgui.input_text("file", self.path)
        if imgui.button("load JSON"):
            try:
                tf = tfio.load(self.path)
                msg = f"loaded {self.path}"
            except MsppError as exc:
                msg = str(exc)
        imgui.same_line()
        if imgui.button("save JSON"):
            try:
                tfio.save(tf, self.path)
                msg = f"saved {self.path}"
            except (MsppError, OSError) as exc:
                msg = str(exc)
        return tf, msg
