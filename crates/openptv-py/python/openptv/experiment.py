"""A Pythonic view of an experiment folder (``parameters/``, ``cal/``, images): load it
once, then project, triangulate and read results as numpy arrays.

All coordinates: pixel (origin top-left, y down) for image positions, world mm for 3D.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterable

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

#: A progress callback: ``progress(stage, frame, done, total)`` after each frame of a stage
#: ("sequence") or once per tracking pass ("track"); raise from it to stop the run.
Progress = Callable[[str, int, int, int], None]


class Experiment:
    """The parameters and calibrations of an experiment folder.

    Arguments:
    path - the experiment folder; relative names in the parameter files are relative to it.
    params_dir - the parameter folder, relative to ``path`` (PyPTV's ``parametersRun1``...).
    splitter - one camera behind a four-view image splitter (PyPTV's YAML ``ptv.splitter``):
        each image (camera 1's name in sequence.par) holds the four views of ptv.par's
        imx x imy, cut as PyPTV's ``image_split(img, order=[0, 1, 3, 2])`` (cameras 1..4:
        top-left, top-right, bottom-right, bottom-left); the views' ``_targets`` are
        ``<image folder>/camK.`` as PyPTV 0.4.3 names them.

    Errors from the files (missing, malformed) raise ``openptv.errors`` exceptions naming
    the file and line.
    """

    def __init__(self, path: Any, params_dir: str = "parameters", splitter: bool = False) -> None:
        self.path = os.fspath(path)
        self.splitter = bool(splitter)
        pdir = os.path.join(self.path, params_dir)
        self.control = ControlParams(1)
        self.control.read_control_par(os.path.join(pdir, "ptv.par"))
        n = self.control.get_num_cams()
        self.sequence_params = SequenceParams(num_cams=n)
        self.sequence_params.read_sequence_par(os.path.join(pdir, "sequence.par"), n)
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
        return range(self.sequence_params.get_first(), self.sequence_params.get_last() + 1)

    def image_path(self, cam: int, frame: int) -> str:
        """The image file of camera ``cam`` (0-based) at ``frame`` (with the splitter: the
        one image that holds every view)."""
        cam = 0 if self.splitter else cam
        name = _openptv.format_frame_name(self.sequence_params.get_img_base_name(cam), int(frame))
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
            base = self.short_base(cam)
            if base_dir is not None:
                base = os.path.join(base_dir, os.path.basename(base))
            ta: TargetArray = read_targets(os.path.join(self.path, base), int(frame))
            out.append(np.array(ta._tuples(), dtype=dtype))
        return out

    # ---- stages ------------------------------------------------------------------------

    def short_base(self, cam: int) -> str:
        """The base name of camera ``cam``'s ``_targets`` files (the sequence image name
        without its frame pattern, relative to the experiment folder; with the splitter
        ``<image folder>/camK.``)."""
        if self.splitter:
            base = self.sequence_params.get_img_base_name(0)
            return _openptv.splitter_target_bases(base, self.num_cams)[cam]
        return _openptv.short_base(self.sequence_params.get_img_base_name(cam))

    def read_image(self, cam: int, frame: int) -> np.ndarray:
        """The (h, w) uint8 image of camera ``cam`` at ``frame`` (16-bit images reduced as
        PyPTV does; with the splitter the camera's view)."""
        if self.splitter:
            w, h = self.control.get_image_size()
            return _openptv.read_view_u8(self.image_path(cam, frame), cam, w, h)
        return _openptv.read_image_u8(self.image_path(cam, frame))

    def detect(self, frame: int) -> list[TargetArray]:
        """PyPTV's detection of one frame: per camera the image, highpass when ptv.par's
        hp_flag is set (``preprocess_image(img, 0, cpar, 25)``), ``target_recognition``
        with targ_rec.par, then ``sort_y()``."""
        from .image_processing import preprocess_image
        from .segmentation import target_recognition

        out = []
        for cam in range(self.num_cams):
            img = self.read_image(cam, frame)
            if self.control.get_hp_flag():
                img = preprocess_image(img, 0, self.control, 25)
            targs = target_recognition(img, self.target_params, cam, self.control)
            targs.sort_y()
            out.append(targs)
        return out

    def sequence(
        self,
        frames: Iterable[int] | None = None,
        progress: Progress | None = None,
        write: bool = True,
    ) -> dict[int, np.ndarray]:
        """The sequence stage as PyPTV's batch runs it: per frame detection,
        correspondences and 3D positions. With ``write`` the ``_targets`` files (next to
        the images) and ``res/rt_is.N`` are written as PyPTV writes them.

        Returns {frame: (n, 3) world positions (mm)}, in rt_is order.
        """
        from .correspondences import MatchedCoords, correspondences
        from .orientation import point_positions

        frames = list(self.frames if frames is None else frames)
        out: dict[int, np.ndarray] = {}
        for done, frame in enumerate(frames, 1):
            targs = self.detect(frame)
            flat = [MatchedCoords(t, self.control, c) for t, c in zip(targs, self.cals)]
            _, corresp, _ = correspondences(targs, flat, self.cals, self.volume, self.control)
            pnrs = np.concatenate(corresp, axis=1) if corresp else np.empty((self.num_cams, 0))
            n = pnrs.shape[1]
            coords = np.empty((n, self.num_cams, 2))
            for cam in range(self.num_cams):
                coords[:, cam] = flat[cam].get_by_pnrs(pnrs[cam])
            pos, _ = point_positions(coords, self.control, self.cals, self.volume)
            out[frame] = pos
            if write:
                for cam, t in enumerate(targs):
                    t.write(os.path.join(self.path, self.short_base(cam)), frame)
                cols = [[int(v) for v in row] for row in pnrs.T]
                pad = max(4, self.num_cams)
                cols = [c + [-1] * (pad - len(c)) for c in cols]
                _openptv.write_rt_is(
                    os.path.join(self.path, "res", f"rt_is.{frame}"), pos.tolist(), cols
                )
            if progress is not None:
                progress("sequence", frame, done, len(frames))
        return out

    def track(self, backward: bool = False, progress: Progress | None = None) -> None:
        """The tracking stage over the sequence results in ``res/`` (liboptv's tracker,
        as optv's ``Tracker(...).full_forward()`` / ``full_backward()``), writing
        ``rt_is``, ``ptv_is``, ``added`` and the ``_targets`` as liboptv."""
        from .tracker import Tracker

        spar = SequenceParams(
            image_base=[os.path.join(self.path, self.short_base(c)) for c in range(self.num_cams)],
            frame_range=(self.sequence_params.get_first(), self.sequence_params.get_last()),
        )
        res = os.path.join(self.path, "res")
        naming = {k: os.path.join(res, v) for k, v in
                  (("corres", "rt_is"), ("linkage", "ptv_is"), ("prio", "added"))}  # fmt: skip
        t = Tracker(self.control, self.volume, self.tracking, spar, self.cals, naming)
        if backward:
            t.full_backward()
        else:
            t.full_forward()
        if progress is not None:
            last = self.sequence_params.get_last()
            progress("track", last, 1, 1)

    def run_dense(
        self,
        method: str = "stb",
        first: int | None = None,
        last: int | None = None,
        out: str | None = None,
        **overrides: Any,
    ) -> dict[str, Any]:
        """``openptv run EXP_DIR --method stb|ipr``: Shake-The-Box (or IPR per frame)
        configured from the experiment (the detection's preprocessing, the particle image
        model and threshold measured per camera, volume self-calibration, the motion from
        liboptv's particle clouds), writing ``res/rt_is.*`` (and for STB ``ptv_is.*``,
        ``trajectories.csv``) into ``out`` (default ``<path>/res``). ``overrides``:
        ``sigma``, ``threshold``, ``search_px``, ``passes``, ``self_calibrate``.

        Returns a summary dict (``rows`` per frame, ``tracks``, ``seconds``, ``sigma_px``,
        ``thresholds``, ``search_px``, ``self_calibrated``)."""
        return _openptv.dense_run(
            self.path, method, first, last, out, splitter=self.splitter, **overrides
        )

    def trajectories(self) -> np.ndarray:
        """The tracking result as trajectories: an (m, 5) array of rows
        ``(trajectory id, frame, x, y, z)`` (world mm), following ``ptv_is``'s links from
        each particle without a predecessor; ids in order of first appearance."""
        res = os.path.join(self.path, "res")
        frames = list(self.frames)
        links = {f: _openptv.read_links(os.path.join(res, f"ptv_is.{f}")) for f in frames}
        rows: list[tuple[int, int, float, float, float]] = []
        tid = 0
        for f in frames:
            for i, (prev, _next, *_xyz, _prio) in enumerate(links[f]):
                if prev >= 0 and f - 1 in links:
                    continue  # continues a trajectory that started earlier
                frame, idx = f, i
                while frame in links and 0 <= idx < len(links[frame]):
                    rec = links[frame][idx]
                    rows.append((tid, frame, rec[2], rec[3], rec[4]))
                    idx, frame = rec[1], frame + 1
                    if idx < 0:
                        break
                tid += 1
        return np.array(rows, dtype=np.float64).reshape(-1, 5)
