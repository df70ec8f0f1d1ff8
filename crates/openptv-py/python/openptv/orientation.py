"""3D positions from several cameras' flat coordinates, as ``optv.orientation``.

Implemented: ``point_positions``, ``single_cam_point_positions``,
``multi_cam_point_positions``, ``dumbbell_target_func``. The calibration functions
(``match_detection_to_ref``, ``external_calibration``, ``full_calibration``) need the core's
calibration module, which has not landed yet: they raise ``NotImplementedError``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _openptv
from ._arrays import float_array
from .calibration import Calibration
from .parameters import ControlParams, VolumeParams

__all__ = [
    "point_positions",
    "single_cam_point_positions",
    "multi_cam_point_positions",
    "dumbbell_target_func",
    "match_detection_to_ref",
    "external_calibration",
    "full_calibration",
]


def _targets3(targets: Any, ncams: int) -> np.ndarray:
    float_array(targets, "targets")
    if targets.ndim != 3 or targets.shape[1] != ncams or targets.shape[2] != 2:
        raise ValueError(
            f"targets must have shape (num_targets, {ncams}, 2), got {targets.shape}"
        )
    return targets


def point_positions(
    targets: np.ndarray,
    cparam: ControlParams,
    cals: Sequence[Calibration],
    vparam: VolumeParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Calculate the 3D positions of the points given by their 2D projections.

    Arguments:
    targets - (num_targets, num_cams, 2) array, the flat metric coordinates of each target
        on the image plane of each camera (x = -1e10 marks a camera without the target).
    cparam - ControlParams, for the media the cameras look through.
    cals - a sequence of Calibration objects, one per camera of ``targets``.
    vparam - VolumeParams (used with a single camera: the point at mid-depth).

    Returns:
    res - (n,3) array, the 3D positions (mm).
    rcm - (n,) array, the mean ray skew distance per point (0 for a single camera).
    """
    if len(cals) == 1:
        return single_cam_point_positions(targets, cparam, cals, vparam)
    return multi_cam_point_positions(targets, cparam, cals)


def single_cam_point_positions(
    targets: np.ndarray,
    cparam: ControlParams,
    cals: Sequence[Calibration],
    vparam: VolumeParams,
) -> tuple[np.ndarray, np.ndarray]:
    """With one camera: the ray's point at mid-depth of the volume (``epi_mm_2D``), rcm 0."""
    _targets3(targets, 1)
    return _openptv.point_positions_arr(
        targets, cparam.get_multimedia_params()._values(), [cals[0]._values()], vparam._values()
    )


def multi_cam_point_positions(
    targets: np.ndarray, cparam: ControlParams, cals: Sequence[Calibration]
) -> tuple[np.ndarray, np.ndarray]:
    """With several cameras: the mean of the pairwise skew-ray midpoints, and the mean
    skew distance (NaN where fewer than two cameras see the point)."""
    _targets3(targets, len(cals))
    return _openptv.point_positions_arr(
        targets,
        cparam.get_multimedia_params()._values(),
        [c._values() for c in cals],
        [0.0] * 12,
    )


def dumbbell_target_func(
    targets: np.ndarray,
    cparam: ControlParams,
    cals: Sequence[Calibration],
    db_length: float,
    db_weight: float,
) -> float:
    """liboptv's ``weighted_dumbbell_precision``: mean ray skew distance plus
    ``db_weight`` times the mean relative error of the dumbbell length (consecutive target
    pairs). ``db_length`` is truncated to an integer, as liboptv's C signature does."""
    _targets3(targets, len(cals))
    n = targets.shape[0]
    pos, rcm = multi_cam_point_positions(targets, cparam, cals)
    length = float(int(db_length))
    len_err_tot = 0.0
    for pt in range(1, n, 2):
        dist = float(np.linalg.norm(pos[pt - 1] - pos[pt]))
        len_err_tot += 1.0 - (length / dist if dist > length else dist / length)
    dtot = 0.0
    for r in rcm:
        dtot += float(r)
    return dtot / n + float(db_weight) * len_err_tot / (0.5 * n)


def _not_yet(name: str) -> NotImplementedError:
    return NotImplementedError(
        f"openptv.orientation.{name} needs the core's calibration module, "
        "which is not in this build yet"
    )


def match_detection_to_ref(
    cal: Calibration, ref_pts: np.ndarray, img_pts: Any, cparam: ControlParams, eps: int = 25
) -> Any:
    """Not implemented yet (raises NotImplementedError); optv's sortgrid matching."""
    raise _not_yet("match_detection_to_ref")


def external_calibration(
    cal: Calibration, ref_pts: np.ndarray, img_pts: np.ndarray, cparam: ControlParams
) -> bool:
    """Not implemented yet (raises NotImplementedError); optv's raw orientation."""
    raise _not_yet("external_calibration")


def full_calibration(
    cal: Calibration,
    ref_pts: np.ndarray,
    img_pts: Any,
    cparam: ControlParams,
    flags: Sequence[str] = [],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Not implemented yet (raises NotImplementedError); optv's bundle adjustment."""
    raise _not_yet("full_calibration")
