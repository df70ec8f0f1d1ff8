"""Multi-camera correspondences, as ``optv.correspondences``."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _openptv
from .calibration import Calibration
from .parameters import ControlParams, VolumeParams
from .tracking_framebuf import TargetArray

__all__ = ["MatchedCoords", "correspondences", "single_cam_correspondence"]

_COORD_UNUSED = -1e10
_PT_UNUSED = -999.0


class MatchedCoords:
    """The flat coordinates (mm) of a camera's targets, sorted by x, each with the target's
    number (optv's coordinate block for the correspondence search).

    Arguments:
    targs - the TargetArray to be converted and matched.
    cpar - ControlParams (image size etc. for conversion).
    cal - Calibration of the camera.
    tol - tolerance of the lens distortion correction, see ``openptv.transforms``.
    reset_numbers - if True (default) numbers the targets (``pnr``) in their current order.
    """

    def __init__(
        self,
        targs: TargetArray,
        cpar: ControlParams,
        cal: Calibration,
        tol: float = 1e-5,
        reset_numbers: bool = True,
    ) -> None:
        if reset_numbers:
            for i in range(len(targs)):
                targs[i].set_pnr(i)
        flat = _openptv.flat_coords_arr(targs._tuples(), cpar._values(), cal._values(), float(tol))
        self._index = np.array([f[0] for f in flat], dtype=np.intp)  # index into targs
        self._pos = np.array([[f[1], f[2]] for f in flat], dtype=np.float64).reshape(-1, 2)
        self._pnr = np.array([targs[int(i)].pnr() for i in self._index], dtype=np.intp)

    def _flat(self) -> list[tuple[int, float, float]]:
        return [(int(i), float(p[0]), float(p[1])) for i, p in zip(self._index, self._pos)]

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns pos - (n,2) flat positions (mm) and pnr - (n,) target numbers."""
        return self._pos.copy(), self._pnr.copy()

    def get_by_pnrs(self, pnrs: np.ndarray) -> np.ndarray:
        """The flat positions (len(pnrs), 2) of the points with the given pnrs; rows of
        pnrs not found are -1e10 (COORD_UNUSED)."""
        out = np.full((len(pnrs), 2), _COORD_UNUSED)
        where = {int(p): k for k, p in enumerate(self._pnr)}
        for row, p in enumerate(np.asarray(pnrs).reshape(-1)):
            k = where.get(int(p))
            if k is not None:
                out[row] = self._pos[k]
        return out


def _pixel(img_pts: TargetArray, pnr: int) -> tuple[float, float]:
    return img_pts[pnr].pos()


def correspondences(
    img_pts: Sequence[TargetArray],
    flat_coords: Sequence[MatchedCoords],
    cals: Sequence[Calibration],
    vparam: VolumeParams,
    cparam: ControlParams,
) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    """Get the correspondences for each clique size (liboptv's ``correspondences``).

    Arguments:
    img_pts - one TargetArray per camera; their ``tnr`` is set to the row of the clique
        using them (``pnr`` should be the target index).
    flat_coords - one MatchedCoords per camera.
    cals - one Calibration per camera.
    vparam - VolumeParams; cparam - ControlParams.

    Returns:
    sorted_pos - list of (c, ?, 2) arrays of pixel positions of the targets of the
        quadruplets, triplets, pairs found (-999 where a camera has none);
    sorted_corresp - list of (c, ?) arrays of the targets' pnr (-1 where none);
    num_targs - optv's count (the total for 4 cameras; for 3 the pairs, for 2 zero: optv's
        indexing, kept).
    """
    num_cams = len(cals)
    if num_cams == 1:
        return single_cam_correspondence(img_pts, flat_coords, cals)
    cliques, counts = _openptv.correspondences_arr(
        [t._tuples() for t in img_pts],
        [f._flat() for f in flat_coords],
        [c._values() for c in cals],
        cparam._values(),
        bool(cparam.get_allCam_flag()),
        vparam._values(),
    )
    for row, pnrs in enumerate(cliques):
        for cam, p in enumerate(pnrs):
            if p >= 0:
                img_pts[cam][p].set_tnr(row)
    sorted_pos, sorted_corresp = [], []
    start = 0
    for k in range(num_cams - 1):
        n = counts[k] if k < len(counts) else 0
        pos = np.full((num_cams, n, 2), _PT_UNUSED)
        corresp = np.full((num_cams, n), -1, dtype=np.int64)
        for j, pnrs in enumerate(cliques[start : start + n]):
            for cam, p in enumerate(pnrs):
                if p >= 0:
                    corresp[cam, j] = p
                    pos[cam, j] = _pixel(img_pts[cam], p)
        start += n
        sorted_pos.append(pos)
        sorted_corresp.append(corresp)
    match_counts = [0] * max(4 - num_cams, 0) + list(counts) + [len(cliques)]
    num_targs = match_counts[num_cams - 1] if num_cams <= 4 else len(cliques)
    return sorted_pos, sorted_corresp, num_targs


def single_cam_correspondence(
    img_pts: Sequence[TargetArray], flat_coords: Sequence[MatchedCoords], cals: Sequence[Any]
) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    """Single camera "correspondence": every target is its own clique, in x order
    (``tnr`` = its row). As optv, ``sorted_pos[0][0, :, 1]`` holds the x pixel coordinate
    too (optv's bug, kept for compatibility)."""
    if not isinstance(flat_coords[0], MatchedCoords):
        raise TypeError(
            f"flat_coords must hold MatchedCoords, got {type(flat_coords[0]).__name__}"
        )
    _, pnrs = flat_coords[0].as_arrays()
    n = len(pnrs)
    pos = np.empty((1, n, 2))
    corresp = np.empty((1, n), dtype=np.int64)
    for row, p in enumerate(pnrs):
        t = img_pts[0][int(p)]
        t.set_tnr(row)
        x = t.pos()[0]
        pos[0, row] = (x, x)
        corresp[0, row] = int(p)
    return [pos], [corresp], n
