"""A Pythonic view of an experiment folder (``parameters/``, ``cal/``, images): load it
once, then project, triangulate and read results as numpy arrays.

All coordinates: pixel (origin top-left, y down) for image positions, world mm for 3D.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import _openptv
from .calibration import Calibration
from .epipolar import epipolar_curve
from .imgcoord import image_coordinates
from .parameters import (
    ControlParams,
    SequenceParams,
    TargetParams,
    TrackingParams,
    VolumeParams,
)
from .tracking_framebuf import TargetArray, read_targets
from .transforms import convert_arr_metric_to_pixel, convert_arr_pixel_to_metric
from .transforms import distorted_to_flat

__all__ = ["Experiment"]

_COORD_UNUSED = -1e10


class Experiment:
    """The parameters and calibrations of an experiment folder.

    Arguments:
    path - the experiment folder; relative names in the parameter files are relative to it.
    params_dir - the parameter folder, relative to ``path`` (PyPTV's ``parametersRun1``...).

    Errors from the files (missing, malformed) raise ``openptv.errors`` exceptions naming
    the file and line.
    """

    def __init__(self, path: Any, params_dir: str = "parameters") -> None:
        self.path = os.fspath(path)
        pdir = os.path.join(self.path, params_dir)
        self.control = ControlParams(1)
        self.control.read_control_par(os.path.join(pdir, "ptv.par"))
        n = self.control.get_num_cams()
        self.sequence = SequenceParams(num_cams=n)
        self.sequence.read_sequence_par(os.path.join(pdir, "sequence.par"), n)
        self.volume = VolumeParams()
        self.volume.read_volume_par(os.path.join(pdir, "criteria.par"))
        self.target_params = TargetParams()
        self.target_params.read(os.path.join(pdir, "targ_rec.par"))
        self.tracking = TrackingParams()
        self.tracking.read_track_par(os.path.join(pdir, "track.par"))
        self.cals: list[Calibration] = []
        for cam in range(n):
            base = os.path.join(self.path, self.control.get_cal_img_base_name(cam))
            cal = Calibration()
            cal.from_file(base + ".ori", base + ".addpar")
            self.cals.append(cal)

    @property
    def num_cams(self) -> int:
        """Number of cameras."""
        return self.control.get_num_cams()

    @property
    def frames(self) -> range:
        """The frame numbers of ``sequence.par`` (inclusive range)."""
        return range(self.sequence.get_first(), self.sequence.get_last() + 1)

    def image_path(self, cam: int, frame: int) -> str:
        """The image file of camera ``cam`` (0-based) at ``frame``."""
        name = _openptv.format_frame_name(self.sequence.get_img_base_name(cam), int(frame))
        return os.path.join(self.path, name)

    def project(self, points: Any) -> np.ndarray:
        """World points (n, 3, mm) to pixel positions in every camera: (num_cams, n, 2)."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        mm = self.control.get_multimedia_params()
        out = np.empty((self.num_cams, len(pts), 2))
        for cam, cal in enumerate(self.cals):
            metric = image_coordinates(pts, cal, mm)
            out[cam] = convert_arr_metric_to_pixel(metric, self.control)
        return out

    def pixel_to_flat(self, cam: int, pixels: Any) -> np.ndarray:
        """Pixel positions (n, 2) of camera ``cam`` to flat metric (n, 2, mm)."""
        px = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 2)
        metric = convert_arr_pixel_to_metric(px, self.control)
        return distorted_to_flat(metric, self.cals[cam])

    def triangulate(self, pixels: Any) -> tuple[np.ndarray, np.ndarray]:
        """Pixel positions (n, num_cams, 2; NaN where a camera does not see the point) to
        world positions (n, 3, mm) and mean ray skew distances (n,, mm)."""
        from .orientation import multi_cam_point_positions

        px = np.asarray(pixels, dtype=np.float64)
        if px.ndim != 3 or px.shape[1:] != (self.num_cams, 2):
            raise ValueError(f"pixels must have shape (n, {self.num_cams}, 2), got {px.shape}")
        flat = np.empty_like(px)
        for cam in range(self.num_cams):
            flat[:, cam] = self.pixel_to_flat(cam, np.nan_to_num(px[:, cam]))
            flat[np.isnan(px[:, cam, 0]), cam, 0] = _COORD_UNUSED
        return multi_cam_point_positions(flat, self.control, self.cals)

    def epipolar_curve(
        self, cam: int, pixel: Any, other_cam: int, num_points: int = 10
    ) -> np.ndarray:
        """The epipolar curve (num_points, 2 pixel) in ``other_cam`` of ``pixel`` in ``cam``,
        across the observation volume's depth."""
        return epipolar_curve(
            np.asarray(pixel, dtype=np.float64),
            self.cals[cam],
            self.cals[other_cam],
            num_points,
            self.control,
            self.volume,
        )

    def targets(self, frame: int, base_dir: str | None = None) -> list[np.ndarray]:
        """The detections of every camera at ``frame`` from the ``_targets`` files next to
        the images (or in ``base_dir``): per camera a structured array with fields
        pnr, x, y, n, nx, ny, sumg, tnr."""
        dtype = np.dtype(
            [("pnr", "i4"), ("x", "f8"), ("y", "f8"), ("n", "i4"), ("nx", "i4"),
             ("ny", "i4"), ("sumg", "i4"), ("tnr", "i4")]
        )  # fmt: skip
        out = []
        for cam in range(self.num_cams):
            base = _openptv.short_base(self.sequence.get_img_base_name(cam))
            if base_dir is not None:
                base = os.path.join(base_dir, os.path.basename(base))
            ta: TargetArray = read_targets(os.path.join(self.path, base), int(frame))
            out.append(np.array(ta._tuples(), dtype=dtype))
        return out
