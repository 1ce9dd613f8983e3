"""Scripted sessions for ``mspp view --script events.json``: the test hook.

A script is a JSON list of events, each an object with a ``type``:

=============  ===================================================================================
``resize``     ``{"type": "resize", "size": [W, H]}``: the window's size (the view refits
               beside the panel, keeping its aspect)
``drag``       ``{"type": "drag", "from": [x, y], "to": [x, y], "button": "left"|"right"|"middle",
               "mods": ["shift"], "steps": 8}``: press, ``steps`` moves (one a frame), release;
               ``x, y`` are view pixels (from the view's top-left corner, wherever the layout
               puts it)
``pointer``    ``{"type": "pointer", "from": [x, y], "to": [x, y], "button": "left", "steps": 4}``:
               a press at ``from``, ``steps`` moves (one a frame) and a release at ``to``, in
               window pixels, delivered as glfw delivers them (through imgui's backend, so the
               panel's edge, arrow and widgets take them; without ``button``, moves only)
``scroll``     ``{"type": "scroll", "steps": 2}``: the wheel (positive zooms in)
``key``        ``{"type": "key", "key": "R"}``: a key as the window gets it (``R``, ``H``,
               ``F1``, ``B``, ``SPACE``, ``LEFT``, ``RIGHT``, ``S``, ``P``, ``TAB``, ``ESCAPE``)
``set``        ``{"type": "set", "name": "method", "value": "half-angle"}``: a panel value
               (the names of :data:`mspp.viewer.state.SETTERS`: ``crop`` takes
               ``[x0, x1, y0, y1, z0, z1]``, ``clip`` a list of ``[nx, ny, nz, d]``,
               ``crop_box`` shows the crop box widget, ``panel``, ``panel_collapsed`` and
               ``panel_width`` the panel's layout)
``screenshot`` ``{"type": "screenshot", "path": "shot.png", "what": "volume"|"window",
               "size": [W, H]}``: after the next full-quality frame, the view without the panel
               (``volume``, the default; at ``size`` if given, rendered offscreen, as is a
               transparent one) or the whole window with it (``window``)
``stats``      ``{"type": "stats", "path": "stats.json"}``: GL objects the renderer owns,
               process RSS, frames drawn, the last frame's statistics
``wait``       ``{"type": "wait", "frames": N}``: draw N frames
``quit``       ``{"type": "quit"}``: close the window (the end of the script does too)
=============  ===================================================================================

Events act through the same methods as the mouse, keyboard and panel do (the viewer's
``press``/``move``/``release``/``scroll``/``key`` and :func:`.state.set_value`); only the OS
event queue is left out. ``pointer`` events go one step further: they enter where glfw's
callbacks would, in imgui's backend, so they reach the panel too.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io._base import read_json

EVENT_FIELDS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "resize": {"size": list},
    "drag": {"from": list, "to": list},
    "pointer": {"from": list, "to": list},
    "scroll": {"steps": (int, float)},
    "key": {"key": str},
    "set": {"name": str, "value": object},
    "screenshot": {"path": str},
    "stats": {"path": str},
    "wait": {"frames": int},
    "quit": {},
}


def load_script(path: str | Path) -> list[dict[str, Any]]:
    """Read and check a script (raises :class:`InputError` naming the bad event)."""
    p = Path(path)
    return check_events(read_json(p, "script"), str(p))


def check_events(events: object, where: str = "script") -> list[dict[str, Any]]:
    """Check that ``events`` is a list of known events with their required fields."""
    if not isinstance(events, list):
        raise InputError(f"{where} must hold a JSON list of events")
    for i, e in enumerate(events):
        kind = e.get("type") if isinstance(e, dict) else None
        if kind not in EVENT_FIELDS:
            raise InputError(
                f"{where}: event {i} needs a type among {', '.join(EVENT_FIELDS)}, got {e!r}"
            )
        for name, typ in EVENT_FIELDS[kind].items():
            if name not in e or not isinstance(e[name], typ):
                raise InputError(f"{where}: event {i} ({kind}) needs {name!r}")
        if kind in ("drag", "pointer", "resize") or (kind == "screenshot" and "size" in e):
            pairs = [e["from"], e["to"]] if "from" in e else [e["size"]]
            if not all(len(p) == 2 and all(isinstance(x, int | float) for x in p) for p in pairs):
                raise InputError(f"{where}: event {i} ({kind}) needs [x, y] pairs of numbers")
    return events


def play(events: list[dict[str, Any]], viewer) -> Iterator[None]:
    """Drive ``viewer`` through ``events``; yields once per frame to draw.

    ``viewer`` offers ``press``, ``move``, ``release``, ``pointer``, ``scroll``, ``key``,
    ``set``, ``resize``, ``view_origin``, ``request_screenshot``, ``write_stats`` and
    ``close``.
    """
    for e in events:
        kind = e["type"]
        if kind == "resize":
            viewer.resize(*e["size"])
            yield
        elif kind == "drag":
            steps = max(1, int(e.get("steps", 8)))
            ox, oy = viewer.view_origin()
            (x0, y0), (x1, y1) = ((x + ox, y + oy) for x, y in (e["from"], e["to"]))
            mods = frozenset(e.get("mods", ()))
            viewer.press(e.get("button", "left"), x0, y0, mods)
            for k in range(1, steps + 1):
                t = k / steps
                viewer.move(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t)
                yield
            viewer.release(e.get("button", "left"))
            yield
        elif kind == "pointer":
            steps = max(1, int(e.get("steps", 4)))
            button = e.get("button")
            (x0, y0), (x1, y1) = e["from"], e["to"]
            viewer.pointer(x0, y0)
            yield  # imgui sees the pointer over what it presses
            viewer.pointer(x0, y0, button, down=True)
            yield
            for k in range(1, steps + 1):
                t = k / steps
                viewer.pointer(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t)
                yield
            viewer.pointer(x1, y1, button, down=False)
            yield
        elif kind == "scroll":
            viewer.scroll(float(e["steps"]))
            yield
        elif kind == "key":
            viewer.key(e["key"].upper())
            yield
        elif kind == "set":
            viewer.set(e["name"], e["value"])
            yield
        elif kind == "screenshot":
            size = tuple(e["size"]) if "size" in e else None
            viewer.request_screenshot(Path(e["path"]), e.get("what", "volume"), size)
            while viewer.screenshot_pending:
                yield
        elif kind == "stats":
            viewer.write_stats(Path(e["path"]))
            yield
        elif kind == "wait":
            for _ in range(e["frames"]):
                yield
        elif kind == "quit":
            break
    viewer.close()
