"""A few recently used values by key: the caches that let the next frame of an animation or an
orbit reuse what the frame before made (resolved settings, a frame's passes, its statistics,
its compiled GL calls)."""

from __future__ import annotations

_MISSING = object()


class Recent:
    """At most ``size`` values by key, the least recently used dropped first (a dict kept in
    order of use). Hold with a value whatever its key names by ``id()``: it then stays alive,
    so the id cannot pass to another object while the entry is here."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: dict = {}

    def get(self, key, default=None):
        """The value of ``key`` (now the most recent), or ``default``."""
        hit = self._items.pop(key, _MISSING)
        if hit is _MISSING:
            return default
        self._items[key] = hit
        return hit

    def put(self, key, value) -> None:
        """``value`` for ``key``, the most recent; the oldest beyond :attr:`size` dropped."""
        self._items.pop(key, None)
        self._items[key] = value
        while len(self._items) > self.size:
            self._items.pop(next(iter(self._items)))

    def values(self):
        """The values, the least recent first."""
        return self._items.values()

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)
