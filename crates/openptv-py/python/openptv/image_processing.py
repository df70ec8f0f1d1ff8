"""Image preprocessing, as ``optv.image_processing`` (8-bit grey images, (h, w) uint8)."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _openptv
from .parameters import ControlParams

__all__ = ["preprocess_image"]


def preprocess_image(
    input_img: np.ndarray,
    filter_hp: int,
    control: ControlParams,
    lowpass_dim: int = 1,
    filter_file: Any = None,
    output_img: np.ndarray | None = None,
) -> np.ndarray:
    """Highpass-filters an image (liboptv's ``prepare_image``): the image minus its box-blur
    lowpass of half-width ``lowpass_dim`` (clamped at 0), interlaced fields split per
    ``control``'s chfield, then for ``filter_hp == 1`` a 3x3 lowpass.

    Arguments:
    input_img - (h, w) uint8 image.
    filter_hp - 0: none; 1: 3x3 lowpass after the highpass; 2: a 3x3 filter read from
        ``filter_file`` (not supported, as in optv under Python 3: ValueError).
    control - ControlParams (chfield).
    lowpass_dim - half-width of the lowpass filter (fast_box_blur's filt_span).
    filter_file - see filter_hp.
    output_img - if given, must have the input's shape; the result is written into it.

    Returns:
    the filtered (h, w) uint8 image.
    """
    if not isinstance(input_img, np.ndarray):
        raise TypeError(
            "Argument 'input_img' has incorrect type (expected numpy.ndarray, "
            f"got {type(input_img).__name__})"
        )
    if input_img.dtype != np.uint8:
        raise ValueError(
            f"Buffer dtype mismatch, expected 'uint8_t' but got '{input_img.dtype.name}'"
        )
    if output_img is not None and output_img.shape != input_img.shape:
        raise ValueError("Different shapes of input and output images.")
    if filter_hp == 2:
        if filter_file is None or not isinstance(filter_file, str):
            raise ValueError("Expecting a filter file name, received None or non-string.")
        raise ValueError("filter_hp == 2 (a filter file) is not supported by openptv yet")
    res = _openptv.preprocess_arr(
        np.ascontiguousarray(input_img), int(filter_hp), int(lowpass_dim), control.get_chfield()
    )
    if output_img is not None:
        output_img[...] = res
        return output_img
    return res
