"""Sensor coordinate transforms, as ``optv.transforms``.

Frames: pixel (origin top-left, y down), metric (sensor mm, origin at the image centre,
y up), flat (metric with distortion and principal point removed). Arrays are (n, 2)
float64.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _openptv
from ._arrays import float_array
from ._util import result_array
from .calibration import Calibration
from .parameters import ControlParams

__all__ = [
    "check_inputs",
    "convert_arr_pixel_to_metric",
    "convert_arr_metric_to_pixel",
    "correct_arr_brown_affine",
    "distort_arr_brown_affine",
    "distorted_to_flat",
]


def check_inputs(inp_arr: Any, out_arr: Any = None) -> np.ndarray:
    """Checks that ``inp_arr`` is (n, 2) and ``out_arr`` (if given) has its shape; returns
    the output array (a new one when ``out_arr`` is None). TypeError otherwise."""
    if not isinstance(inp_arr, np.ndarray):
        raise TypeError(f"a bytes-like object is required, not '{type(inp_arr).__name__}'")
    if inp_arr.ndim != 2 or inp_arr.shape[1] != 2:
        raise TypeError("Only two-column arrays accepted for conversion.")
    if out_arr is None:
        return np.empty_like(inp_arr, dtype=np.float64)
    if out_arr.shape != inp_arr.shape:
        s_in = list(inp_arr.shape) + [0] * (8 - inp_arr.ndim)
        s_out = list(out_arr.shape) + [0] * (8 - out_arr.ndim)
        raise TypeError(f"Unmatching shape of input and output arrays: {s_in} != {s_out}")
    return out_arr


def _prep(input: Any, out: Any) -> np.ndarray:
    float_array(input, "input")
    check_inputs(input, out)
    return input


def convert_arr_pixel_to_metric(
    input: np.ndarray, control: ControlParams, out: np.ndarray | None = None
) -> np.ndarray:
    """Pixel (n, 2) to metric sensor mm, per ``control``'s image size, pixel pitch and
    interlace mode. Returns ``out`` (filled) or a new array."""
    _prep(input, out)
    res = _openptv.pixel_to_metric_arr(input, control._values())
    return result_array(res, out)


def convert_arr_metric_to_pixel(
    input: np.ndarray, control: ControlParams, out: np.ndarray | None = None
) -> np.ndarray:
    """Metric sensor mm (n, 2) to pixel. Returns ``out`` (filled) or a new array."""
    _prep(input, out)
    res = _openptv.metric_to_pixel_arr(input, control._values())
    return result_array(res, out)


def correct_arr_brown_affine(
    input: np.ndarray, calibration: Calibration, out: np.ndarray | None = None
) -> np.ndarray:
    """Removes Brown + affine distortion (liboptv's ``correct_brown_affin``) from metric
    positions (n, 2), without the principal point shift."""
    _prep(input, out)
    res = _openptv.correct_brown_affine_arr(input, calibration._values())
    return result_array(res, out)


def distort_arr_brown_affine(
    input: np.ndarray, calibration: Calibration, out: np.ndarray | None = None
) -> np.ndarray:
    """Applies Brown + affine distortion (``distort_brown_affin``) to metric positions
    (n, 2), without the principal point shift."""
    _prep(input, out)
    res = _openptv.distort_brown_affine_arr(input, calibration._values())
    return result_array(res, out)


def distorted_to_flat(
    inp: np.ndarray, calibration: Calibration, out: np.ndarray | None = None, tol: float = 1e-5
) -> np.ndarray:
    """Full, exact conversion of distorted metric coordinates to flat unshifted metric
    coordinates (liboptv's ``dist_to_flat``).

    Arguments:
    inp - input (n,2) array, distorted metric coordinates.
    calibration - Calibration object that holds parameters needed for transformation.
    out - (optional) ndarray, same shape as input. If given, result is placed in the
        memory belonging to this array.
    tol - (optional) tolerance of improvement in predicting radial position between
        iterations of the correction loop.

    Returns:
    the out array with metric flat unshifted coordinates, or a new array of the correct
    size with the same results.
    """
    float_array(inp, "inp")
    if inp.ndim != 2 or inp.shape[1] != 2:
        raise ValueError("Input array must have shape (n,2)")
    if out is not None and out.shape != inp.shape:
        raise ValueError("Output array must have same shape as input array")
    res = _openptv.distorted_to_flat_arr(inp, calibration._values(), float(tol))
    return result_array(res, out)


def flat_to_distorted(
    inp: np.ndarray, calibration: Calibration, out: np.ndarray | None = None
) -> np.ndarray:
    """Flat metric (n, 2) to distorted metric (liboptv's ``flat_to_dist``; not in optv)."""
    float_array(inp, "inp")
    if inp.ndim != 2 or inp.shape[1] != 2:
        raise ValueError("Input array must have shape (n,2)")
    res = _openptv.flat_to_distorted_arr(inp, calibration._values())
    return result_array(res, out)
