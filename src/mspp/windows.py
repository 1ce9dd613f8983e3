"""Value windows: which data values map onto ``s`` in [0, 1] of the transfer function.

A window is ``LO,HI``, ``auto`` (starts above the histogram's background peak,
:meth:`Volume.suggested_window`), ``full`` (the data range), or a preset by modality:

- CT presets are absolute Hounsfield units (level / width as radiologists give them), for data
  in HU (a DICOM CT series is rescaled to HU on reading).
- MRI intensities have no units, so the MRI presets are percentiles of the non-zero voxels.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .errors import InputError, MsppWarning
from .scene import TransferFunction, Volume, constant_width


@dataclass(frozen=True)
class WindowPreset:
    """A named window: absolute ``(level, width)`` or ``percentiles`` of non-zero voxels."""

    name: str
    description: str
    level_width: tuple[float, float] | None = None
    percentiles: tuple[float, float] | None = None

    def window(self, volume: Volume) -> tuple[float, float]:
        """The window ``(lo, hi)`` for ``volume``."""
        if self.level_width is not None:
            level, width = self.level_width
            lo, hi = level - width / 2, level + width / 2
            vlo, vhi = volume.value_range
            if hi < vlo or lo > vhi:
                warnings.warn(
                    f"window {self.name} ({lo:g}..{hi:g} HU) lies outside the data range"
                    f" {vlo:g}..{vhi:g}: is {volume.name} in Hounsfield units?",
                    MsppWarning,
                    stacklevel=2,
                )
            return lo, hi
        data = volume.data
        step = max(1, round((data.size / 4e6) ** (1 / 3)))
        sample = np.asarray(data[::step, ::step, ::step]).ravel()
        sample = sample[np.isfinite(sample) & (sample != 0)] if sample.size else sample
        if sample.size == 0:
            return volume.full_window
        lo, hi = (float(x) for x in np.percentile(sample, self.percentiles))
        return (lo, hi) if hi > lo else volume.full_window


WINDOW_PRESETS: dict[str, WindowPreset] = {
    p.name: p
    for p in (
        WindowPreset("ct-bone", "CT bone, level 400 HU, width 1800", level_width=(400, 1800)),
        WindowPreset("ct-soft", "CT soft tissue, level 40 HU, width 400", level_width=(40, 400)),
        WindowPreset(
            "ct-vessels", "CT angiography, level 350 HU, width 500", level_width=(350, 500)
        ),
        WindowPreset("ct-lung", "CT lung, level -600 HU, width 1500", level_width=(-600, 1500)),
        WindowPreset("ct-brain", "CT brain, level 40 HU, width 80", level_width=(40, 80)),
        WindowPreset(
            "mri", "MRI, 1st to 99.5th percentile of non-zero voxels", percentiles=(1, 99.5)
        ),
        WindowPreset(
            "mri-bright", "MRI bright structures, 50th to 99.9th percentile", percentiles=(50, 99.9)
        ),
    )
}
"""Window presets by name (``--window NAME``)."""


def constant_window(value: float, tf: TransferFunction) -> tuple[float, float]:
    """The window for a constant volume: one unit wide (:func:`~mspp.scene.constant_width`),
    placed so that ``value`` falls where
    ``tf`` is most opaque (the highest such ``s``; ``s = 1`` for every preset), so the volume
    shows instead of landing on the transparent ``s = 0`` of a ``value .. value + 1`` window."""
    s = np.array([p[0] for p in tf.opacity])
    a = np.array([p[1] for p in tf.opacity])
    best = float(s[np.flatnonzero(a == a.max())[-1]])
    w = constant_width(value)
    return value - best * w, value + (1.0 - best) * w


def resolve_window(spec, volume: Volume) -> tuple[float, float]:
    """The window for ``spec``: ``(lo, hi)``, ``"auto"`` (also ``None``), ``"full"`` (the data
    range) or a preset name.

    Raises
    ------
    InputError
        An unknown name or a window with ``lo >= hi``.
    """
    if spec == "auto" or spec is None:
        return volume.suggested_window()
    if spec == "full":
        return volume.full_window
    if isinstance(spec, str):
        preset = WINDOW_PRESETS.get(spec)
        if preset is None:
            raise InputError(
                f"unknown window {spec!r}; give LO,HI, auto, full or one of"
                f" {', '.join(WINDOW_PRESETS)}"
            )
        return preset.window(volume)
    return Volume._check_window(spec)


def choose_window(
    volume: Volume,
    spec=None,
    tf: TransferFunction | None = None,
    default="auto",
) -> tuple[float, float]:
    """The window a frame maps onto the transfer function, the same for the CLI, the API,
    the viewer and the notebook: ``spec`` when given (as :func:`resolve_window` takes it);
    else the volume's own window; else the data range an imported transfer function was made
    for (``tf.data_range``, a ParaView colour map); else ``default`` (``auto``). A constant
    volume's ``auto`` and ``full`` windows put its value where ``tf`` is most opaque
    (:func:`constant_window`)."""
    lo, hi = volume.value_range
    constant = volume.has_finite_values and lo == hi
    named = isinstance(spec, str) and spec in ("auto", "full")
    if spec is not None and not (constant and named):
        return resolve_window(spec, volume)
    if volume.window is not None:
        return volume.window
    if tf is not None and tf.data_range is not None:
        return tf.data_range
    if constant and tf is not None:
        return constant_window(lo, tf)
    return resolve_window(default, volume)
