"""Playing a time series in ``mspp view`` (and the rate the notebook widget would share):
:class:`Playback` decides when the next step is due, drops to interaction quality while
full-quality frames cannot keep up, and measures the steps per second. What is played is a
:class:`mspp.series.Series` (:func:`mspp.load_series`), read a step at a time; every step is
written into the volume texture already on the GPU (same dims and type).
"""

from __future__ import annotations

from collections import deque

from ..errors import InputError

MAX_PLAY_RATE = 120.0


class Playback:
    """When a playing series advances, at what quality, and how fast it really goes (the
    viewer and the notebook widget share it; no GL, no clock of its own: times are given).

    A step is due ``1 / rate`` seconds after the last. While full-quality frames take longer
    than that, :attr:`behind` is set and the player draws interaction-quality frames
    (:meth:`mspp.viewer.state.ViewerState.render_kwargs` with ``preview``); a paused series
    is drawn at full quality again. :meth:`steps_per_second` is the rate measured over the
    last steps."""

    WINDOW = 16  # steps the measured rate is taken over

    def __init__(self, rate: float = 10.0) -> None:
        self.rate = check_rate(rate)
        self._steps: deque[float] = deque(maxlen=self.WINDOW)
        self._last: float | None = None
        self.still_ms: float | None = None  # the last full-quality frame's time

    @property
    def behind(self) -> bool:
        """Full-quality frames cannot keep up with the rate."""
        return self.still_ms is not None and self.still_ms > 1000.0 / self.rate

    def due(self, now: float) -> bool:
        """Whether the next step is due at time ``now`` (seconds)."""
        return self._last is None or now - self._last >= 1.0 / self.rate

    def stepped(self, now: float) -> None:
        """A step was shown at ``now``."""
        self._last = now
        self._steps.append(now)

    def rendered(self, ms: float, preview: bool) -> None:
        """A frame took ``ms`` (full quality unless ``preview``)."""
        if not preview:
            self.still_ms = ms

    def stop(self) -> None:
        """Playing stopped: the measured rate starts again."""
        self._steps.clear()
        self._last = None

    def steps_per_second(self) -> float | None:
        """Steps shown per second over the last :data:`WINDOW` steps (None before two)."""
        if len(self._steps) < 2 or self._steps[-1] <= self._steps[0]:
            return None
        return (len(self._steps) - 1) / (self._steps[-1] - self._steps[0])


def check_rate(rate) -> float:
    """A play rate in steps per second, in (0, :data:`MAX_PLAY_RATE`]."""
    r = float(rate)
    if not 0.0 < r <= MAX_PLAY_RATE:
        raise InputError(
            f"play rate must be in (0, {MAX_PLAY_RATE:g}] steps per second, got {rate!r}"
        )
    return r
