"""Mouse interaction as pure functions on the scene dataclasses: orbit, zoom, pan, light drag.

Shared by the window (:mod:`.app`), the notebook widget (:mod:`.notebook`) and the browser
page (:mod:`mspp.serve`); no GL, no GUI, so the tests check the arithmetic directly.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..scene import Camera, Light, PointLight

ORBIT_DEG_PER_PIXEL = 0.4
LIGHT_DEG_PER_PIXEL = 0.4
ZOOM_PER_STEP = 0.9
MAX_ELEVATION = 89.0
LIGHT_MODIFIERS = frozenset({"shift", "ctrl", "control", "meta"})
"""Held with the left button, any of these moves the light instead of the camera."""


def orbit(camera: Camera, dx: float, dy: float) -> Camera:
    """Turn the camera about its target by a drag of ``(dx, dy)`` pixels (x right, y down):
    dragging right turns the volume right, dragging down tilts its top towards the viewer."""
    el = camera.elevation + dy * ORBIT_DEG_PER_PIXEL
    return replace(
        camera,
        azimuth=(camera.azimuth - dx * ORBIT_DEG_PER_PIXEL) % 360.0,
        elevation=float(np.clip(el, -MAX_ELEVATION, MAX_ELEVATION)),
    )


def zoom(camera: Camera, steps: float, extents: np.ndarray) -> Camera:
    """Move the eye towards the target by ``ZOOM_PER_STEP`` per wheel step (positive = in),
    kept between a twentieth and twenty times the fitted distance."""
    fit = replace(camera, distance=None).resolved_distance(extents)
    d = camera.resolved_distance(extents) * ZOOM_PER_STEP**steps
    return replace(camera, distance=float(np.clip(d, 0.05 * fit, 20.0 * fit)))


def pan(camera: Camera, dx: float, dy: float, extents: np.ndarray, height: int) -> Camera:
    """Slide the target in the view plane so that the volume follows a drag of ``(dx, dy)``
    pixels in a viewport ``height`` pixels high."""
    right, up, _ = camera.basis()
    d = camera.resolved_distance(extents)
    per_pixel = 2.0 * d * math.tan(math.radians(camera.fov) / 2) / max(height, 1)
    target = np.asarray(camera.target) - (right * dx - up * dy) * per_pixel
    return replace(camera, target=tuple(float(x) for x in target))


def _rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    a = math.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


def move_light(light: Light, camera: Camera, dx: float, dy: float) -> Light:
    """Swing the light's direction by a drag of ``(dx, dy)`` pixels about the camera's up and
    right axes, in the light's own space (it keeps its ``space``); a point light swings about
    the camera's target."""
    right, up, _ = camera.basis()
    rot = _rotation(right, dy * LIGHT_DEG_PER_PIXEL) @ _rotation(up, dx * LIGHT_DEG_PER_PIXEL)
    if isinstance(light, PointLight):
        target = np.asarray(camera.target)
        p = target + rot @ (light.world_position(camera) - target)
        if light.space == "view":
            p = camera.basis() @ (p - target)
        return replace(light, position=tuple(float(x) for x in p))
    d = light.world_direction(camera)
    d = rot @ d
    if light.space == "view":
        d = camera.basis() @ d
    return replace(light, direction=tuple(float(x) for x in d))


def drag(state, button: str, mods, dx: float, dy: float, height: int) -> None:
    """Apply a drag of ``(dx, dy)`` pixels to a viewer ``state`` (its ``camera``, ``light``
    and ``volume``): the left button orbits, with shift or ctrl (:data:`LIGHT_MODIFIERS`,
    case aside) it moves the light, the right or middle button pans in a view ``height``
    pixels high. The one mapping of the window, the notebook widget and the browser page."""
    if button == "left" and any(m.lower() in LIGHT_MODIFIERS for m in mods):
        state.light = move_light(state.light, state.camera, dx, dy)
    elif button == "left":
        state.camera = orbit(state.camera, dx, dy)
    else:
        state.camera = pan(state.camera, dx, dy, state.volume.extents, height)
