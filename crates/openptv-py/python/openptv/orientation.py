"""3D positions from several cameras' flat coordinates, as ``optv.orientation``.

Intersection: ``point_positions``, ``single_cam_point_positions``,
``multi_cam_point_positions``, ``dumbbell_target_func``. Calibration (the core's
``calibration`` module, liboptv's algorithms): ``match_detection_to_ref``,
``external_calibration``, ``full_calibration``.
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


def match_detection_to_ref(
    cal: Calibration, ref_pts: np.ndarray, img_pts: Any, cparam: ControlParams, eps: int = 25
) -> Any:
    """Match detected targets to the projections of known 3D points (liboptv's sortgrid).

    Arguments:
    cal - Calibration of the camera.
    ref_pts - (n,3) array, the known 3D positions (world mm).
    img_pts - TargetArray of the detections (pixels).
    cparam - ControlParams.
    eps - search half-width around each projection, pixels.

    Returns:
    a TargetArray of n targets: slot i holds the detection nearest to point i's projection
    (``pnr() == i``) or an unused slot (``pnr() == -999``).
    """
    from .tracking_framebuf import TargetArray

    ref = _ref_points(ref_pts)
    out = _openptv.sortgrid_targets(
        cal._values(), cparam._values(), ref, img_pts._tuples(), float(eps)
    )
    return TargetArray._from_tuples(out)


def _ref_points(ref_pts: Any) -> np.ndarray:
    ref = np.ascontiguousarray(ref_pts, dtype=np.float64)
    if ref.ndim != 2 or ref.shape[1] != 3:
        raise ValueError(f"ref_pts must have shape (n, 3), got {ref.shape}")
    return ref


def external_calibration(
    cal: Calibration, ref_pts: np.ndarray, img_pts: np.ndarray, cparam: ControlParams
) -> bool:
    """Update the external calibration with results of raw orientation (liboptv's
    raw_orient): adjusts position and angles so that ``ref_pts`` (n,3, world mm) project
    onto ``img_pts`` (n,2, pixels); the distortion of ``cal`` is reset (as liboptv does).

    Returns True if the iteration converged, False otherwise (``cal`` then holds the last
    iterate, as in optv; not computable at all, e.g. < 3 points: ``cal`` unchanged).
    """
    ref = _ref_points(ref_pts)
    img = np.ascontiguousarray(img_pts, dtype=np.float64)
    res = _openptv.raw_orient_points(cal._values(), cparam._values(), ref, img)
    if res is None:
        return False
    values, converged = res
    cal._v[:] = values
    return bool(converged)


def full_calibration(
    cal: Calibration,
    ref_pts: np.ndarray,
    img_pts: Any,
    cparam: ControlParams,
    flags: Sequence[str] = [],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Performs a full calibration (liboptv's orient), updating ``cal`` on success.

    Arguments:
    cal - Calibration; overwritten with the result if the iteration succeeded.
    ref_pts - (n,3) array, the known 3D positions (world mm).
    img_pts - TargetArray sorted by matching reference point (``match_detection_to_ref``);
        target i is used when its ``pnr() == i``.
    cparam - ControlParams.
    flags - names of the freed parameters: 'cc', 'xh', 'yh', 'k1', 'k2', 'k3', 'p1', 'p2',
        'scale', 'shear'.

    Returns:
    ret - (len(img_pts), 2) residuals (metric mm): rows are taken in order from liboptv's
        residual vector (used points first, then the 10 identity residuals), as optv; rows
        beyond it are NaN (optv reads past its buffer there).
    used - (len(img_pts),) int32, the targets' pnr.
    err_est - (160,) float64; the first 20 are liboptv's sigmabeta (19 parameter standard
        errors + sigma0), the rest 0.

    Raises openptv.errors.CalibrationError (a ValueError) "Orientation iteration failed,
    need better setup." with the core's reason.
    """
    ref = _ref_points(ref_pts)
    values, resid, _used_pts, sigmabeta = _openptv.orient_targets(
        cal._values(), cparam._values(), ref, img_pts._tuples(), [str(f) for f in flags]
    )
    cal._v[:] = values
    n = len(img_pts)
    ret = np.full((n, 2), np.nan)
    k = min(n, len(resid) // 2)
    ret[:k] = np.asarray(resid[: 2 * k], dtype=np.float64).reshape(k, 2)
    used = np.array([img_pts[i].pnr() for i in range(n)], dtype=np.int32)
    err_est = np.zeros(160)
    err_est[: len(sigmabeta)] = sigmabeta
    return ret, used, err_est
