"""Epipolar curves through refraction, as ``optv.epipolar``."""

from __future__ import annotations

import numpy as np

from . import _openptv
from .calibration import Calibration
from .parameters import ControlParams, VolumeParams

__all__ = ["epipolar_curve"]


def epipolar_curve(
    image_point: np.ndarray,
    origin_cam: Calibration,
    project_cam: Calibration,
    num_points: int,
    cparam: ControlParams,
    vparam: VolumeParams,
) -> np.ndarray:
    """Get the points lying on the epipolar line from one camera to the other, on the
    edges of the observed volume. Gives pixel coordinates.

    Arguments:
    image_point - the 2D point (distorted pixel coordinates) in the camera seeing it.
    origin_cam - Calibration of the camera seeing the point.
    project_cam - Calibration of the camera on which the line is projected.
    num_points - the number of points to generate along the line (>= 2 for both ends).
    cparam - ControlParams; vparam - VolumeParams (only ``Zmin_lay[0]``, ``Zmax_lay[0]``).

    Returns:
    (num_points, 2) array of pixel positions in the projection camera of points on the ray
    from the minimal Z to the maximal Z of the observed volume.
    """
    pt = np.asarray(image_point, dtype=np.float64).reshape(-1)
    if pt.shape != (2,):
        raise ValueError("image_point must have 2 elements")
    if int(num_points) < 0:
        raise ValueError("num_points must be >= 0")
    return _openptv.epipolar_curve_arr(
        pt.tolist(),
        origin_cam._values(),
        project_cam._values(),
        int(num_points),
        cparam._values(),
        vparam._values(),
    )
