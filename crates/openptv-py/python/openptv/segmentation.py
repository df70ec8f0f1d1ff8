"""Particle detection, as ``optv.segmentation``."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import _openptv
from .parameters import ControlParams, TargetParams
from .tracking_framebuf import TargetArray

__all__ = ["target_recognition"]


def target_recognition(
    img: np.ndarray,
    tpar: TargetParams,
    cam: int,
    cparam: ControlParams,
    subrange_x: Sequence[int] | None = None,
    subrange_y: Sequence[int] | None = None,
) -> TargetArray:
    """Detects targets (particle images) in an image with liboptv's ``targ_rec``.

    Arguments:
    img - (h, w) uint8 image, h x w as ``cparam``'s image size.
    tpar - TargetParams (thresholds; ``cam`` selects the grey threshold).
    cam - camera number, 0-based.
    cparam - ControlParams.
    subrange_x, subrange_y - (min, max) pixel ranges to search; default the whole image.
        As in optv, ``img.shape`` must equal ``(subrange_y[1], subrange_x[1])``.

    Returns:
    a TargetArray in scan order, ``pnr`` = index, ``tnr`` = -1 (one fake target at (1, 1)
    when nothing is found, as liboptv).
    """
    imx, imy = cparam.get_image_size()
    xmin, xmax = (0, imx) if subrange_x is None else (int(subrange_x[0]), int(subrange_x[1]))
    ymin, ymax = (0, imy) if subrange_y is None else (int(subrange_y[0]), int(subrange_y[1]))
    if img.shape[0] != ymax or img.shape[1] != xmax:
        raise ValueError("dimensions are not correct")
    if img.dtype != np.uint8:
        raise ValueError(f"Buffer dtype mismatch, expected 'uint8_t' but got '{img.dtype.name}'")
    out = _openptv.targ_rec_arr(
        np.ascontiguousarray(img), tpar._values(), int(cam), xmin, xmax, ymin, ymax
    )
    return TargetArray._from_tuples(out)
