"""Shared argument handling of ``openptv.ipr``, ``openptv.stb`` and ``openptv.synth``."""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from .calibration import Calibration
from .parameters import ControlParams, VolumeParams


def camera_setup(
    cals: Sequence[Calibration | Sequence[float]],
    control: ControlParams | Sequence[float],
    volume: VolumeParams | Sequence[float],
) -> tuple[list[list[float]], list[float], list[float]]:
    """The flat value lists of the bindings from openptv objects (``Calibration``,
    ``ControlParams``, ``VolumeParams``, as ``openptv.Experiment`` holds them) or from the
    flat lists themselves (19 calibration, 9 control, 12 volume values)."""

    def vals(x: Any) -> list[float]:
        return [float(v) for v in (x._values() if hasattr(x, "_values") else x)]

    return [vals(c) for c in cals], vals(control), vals(volume)


def grey(images: Sequence[Any]) -> list[np.ndarray]:
    """One frame's images as C-contiguous float32 (imy, imx) arrays (grey values)."""
    return [np.ascontiguousarray(np.asarray(img), dtype=np.float32) for img in images]


def saturation_of(images: Sequence[Any]) -> float | None:
    """The sensor's largest value from the images' integer dtype (uint8: 255, uint16:
    65535), else None (the parameters' value is used)."""
    dts = {np.asarray(i).dtype for i in images}
    if dts and all(np.issubdtype(d, np.integer) for d in dts):
        return float(max(np.iinfo(d).max for d in dts))
    return None


def path(p: Any) -> str:
    """A path argument as str."""
    return os.fspath(p)
