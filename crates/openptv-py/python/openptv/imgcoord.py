"""Projection of 3D world points (mm) into a camera, as ``optv.imgcoord``."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _openptv
from ._arrays import float_array
from ._util import result_array
from .calibration import Calibration
from .parameters import MultimediaParams

__all__ = ["check_arrays", "flat_image_coordinates", "image_coordinates"]


def check_arrays(input: Any, output: Any) -> None:
    """TypeError unless ``input`` is (n, 3) and ``output`` has n rows."""
    if not isinstance(input, np.ndarray) or not isinstance(output, np.ndarray):
        raise TypeError("input and output must be numpy arrays")
    if input.ndim != 2 or input.shape[1] != 3:
        raise TypeError("Input matrix must have three columns (each row for 3d coordinate).")
    if output.shape[0] != input.shape[0]:
        raise TypeError(
            "Unmatching number of rows in input and output arrays: "
            f"({input.shape[0]},{input.shape[1]}) != ({output.shape[0]},{output.shape[1]})"
        )


def _run(fn: Any, input: Any, cal: Calibration, mult_params: MultimediaParams, output: Any):
    float_array(input, "input")
    if output is not None:
        check_arrays(input, output)
    elif input.ndim != 2 or input.shape[1] != 3:
        raise TypeError("Input matrix must have three columns (each row for 3d coordinate).")
    res = fn(input, cal._values(), mult_params._values())
    return result_array(res, output)


def flat_image_coordinates(
    input: np.ndarray,
    cal: Calibration,
    mult_params: MultimediaParams,
    output: np.ndarray | None = None,
) -> np.ndarray:
    """Projects world points (n, 3, mm) through the media to flat (undistorted, principal
    point removed) metric image coordinates (n, 2, mm)."""
    return _run(_openptv.flat_image_coordinates_arr, input, cal, mult_params, output)


def image_coordinates(
    input: np.ndarray,
    cal: Calibration,
    mult_params: MultimediaParams,
    output: np.ndarray | None = None,
) -> np.ndarray:
    """Projects world points (n, 3, mm) through the media to distorted metric image
    coordinates (n, 2, mm), Brown + affine distortion applied."""
    return _run(_openptv.image_coordinates_arr, input, cal, mult_params, output)
