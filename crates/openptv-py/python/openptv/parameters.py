"""Parameter objects, as ``optv.parameters``.

Plain Python objects with optv 0.3.2's constructors, getters and setters; the legacy
``.par`` files are parsed by the Rust core, whose errors (``openptv.errors.ParseError``,
``FileError``; both ``OSError`` subclasses like optv's ``IOError``) name the file, the line
and the expected value.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _openptv
from ._util import fspath

__all__ = [
    "MultimediaParams",
    "TrackingParams",
    "SequenceParams",
    "VolumeParams",
    "ControlParams",
    "TargetParams",
]


class MultimediaParams:
    """Refractive media: camera side n1, up to 3 layers (n2, thickness d in mm), object
    side n3. liboptv (and the core) use only the first layer.

    Arguments (all optional):
    n1 - index of refraction of the first medium (air = 1.0)
    n2 - sequence of indices of refraction of intermediate layers
    n3 - index of refraction of the last medium
    d - sequence of thickness values for intermediate layers
    """

    def __init__(
        self,
        n1: float = 1.0,
        n2: Sequence[float] | None = None,
        n3: float = 1.0,
        d: Sequence[float] | None = None,
    ) -> None:
        self._n1 = float(n1)
        self._n3 = float(n3)
        self._n2 = np.zeros(3)
        self._d = np.zeros(3)
        self._nlay = 0
        if n2 is not None and d is not None:
            self.set_layers(n2, d)

    def _values(self) -> list[float]:
        return [self._n1, float(self._n2[0]), self._n3, float(self._d[0])]

    def get_nlay(self) -> int:
        return self._nlay

    def get_n1(self) -> float:
        return self._n1

    def set_n1(self, n1: float) -> None:
        self._n1 = float(n1)

    def set_layers(self, refr_index: Sequence[float], thickness: Sequence[float]) -> None:
        """Sets the intermediate layers (at most 3): indices and thicknesses (mm)."""
        # Element by element, as optv: a non-number element raises TypeError.
        n2 = np.array([float(v) for v in refr_index], dtype=np.float64)
        d = np.array([float(v) for v in thickness], dtype=np.float64)
        if len(n2) != len(d):
            raise ValueError("Lengths of layer indices and thicknesses must be equal")
        if len(n2) > 3:
            raise ValueError("At most 3 layers are supported")
        self._n2[: len(n2)] = n2
        self._d[: len(d)] = d
        self._nlay = len(n2)

    def get_n2(self, copy: bool = True) -> np.ndarray:
        """The 3 layer indices; ``copy=False`` returns the object's own array."""
        return self._n2.copy() if copy else self._n2

    def get_d(self, copy: bool = True) -> np.ndarray:
        """The 3 layer thicknesses (mm); ``copy=False`` returns the object's own array."""
        return self._d.copy() if copy else self._d

    def get_n3(self) -> float:
        return self._n3

    def set_n3(self, n3: float) -> None:
        self._n3 = float(n3)

    def __eq__(self, other: object) -> bool:
        # liboptv's compare_mm_np: n2[0], d[0], nlay, n1, n3.
        if not isinstance(other, MultimediaParams):
            return NotImplemented
        return (
            self._n2[0] == other._n2[0]
            and self._d[0] == other._d[0]
            and self._nlay == other._nlay
            and self._n1 == other._n1
            and self._n3 == other._n3
        )

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"MultimediaParams(n1={self._n1}, n2={self._n2[: self._nlay].tolist()}, "
            f"n3={self._n3}, d={self._d[: self._nlay].tolist()})"
        )


class TrackingParams:
    """Tracking limits (``track.par``): velocities per axis (mm/frame), angle (gon),
    acceleration (mm/frame^2), whether to add particles.

    Arguments (all optional):
    accel_lim - the limit on the norm of acceleration, [L/frame**2]
    angle_lim - the limit on angle between two path links, [gon]
    velocity_lims - a 3x2 array, the min and max velocity in each axis, [L/frame]
    add_particle - whether or not to add a new particle (boolean int).
    """

    _FIELDS = (
        "dacc", "dangle", "dvxmax", "dvxmin", "dvymax", "dvymin", "dvzmax", "dvzmin",
        "dsumg", "dn", "dnx", "dny", "add",
    )  # fmt: skip

    def __init__(
        self,
        accel_lim: float = 0.0,
        angle_lim: float = 0.0,
        velocity_lims: Sequence[Sequence[float]] | None = None,
        add_particle: int = 0,
    ) -> None:
        self.dacc = float(accel_lim)
        self.dangle = float(angle_lim)
        v = np.zeros((3, 2)) if velocity_lims is None else np.asarray(velocity_lims, float)
        self.dvxmin, self.dvxmax = float(v[0][0]), float(v[0][1])
        self.dvymin, self.dvymax = float(v[1][0]), float(v[1][1])
        self.dvzmin, self.dvzmax = float(v[2][0]), float(v[2][1])
        self.add = int(add_particle)
        # liboptv's integer criteria (unused by its tracker).
        self.dsumg = 0
        self.dn = 0
        self.dnx = 0
        self.dny = 0

    def _values(self) -> list[float]:
        return [
            self.dvxmin, self.dvxmax, self.dvymin, self.dvymax, self.dvzmin, self.dvzmax,
            self.dangle, self.dacc, float(self.add),
        ]  # fmt: skip

    def read_track_par(self, filename: Any) -> None:
        """Reads tracking parameters from an old-style .par file having the objects'
        arguments ordered one per line."""
        v, add = _openptv.read_track_par(fspath(filename))
        (self.dvxmin, self.dvxmax, self.dvymin, self.dvymax, self.dvzmin, self.dvzmax,
         self.dangle, self.dacc) = v  # fmt: skip
        self.add = int(add)
        self.dsumg = self.dn = self.dnx = self.dny = 0

    def get_dacc(self) -> float:
        return self.dacc

    def set_dacc(self, dacc: float) -> None:
        self.dacc = float(dacc)

    def get_dangle(self) -> float:
        """The angle limit in [gon] (gradians)."""
        return self.dangle

    def set_dangle(self, dangle: float) -> None:
        """Set the angle limit for tracking, in [gon] (gradians)."""
        self.dangle = float(dangle)

    def get_dvxmax(self) -> float:
        return self.dvxmax

    def set_dvxmax(self, dvxmax: float) -> None:
        self.dvxmax = float(dvxmax)

    def get_dvxmin(self) -> float:
        return self.dvxmin

    def set_dvxmin(self, dvxmin: float) -> None:
        self.dvxmin = float(dvxmin)

    def get_dvymax(self) -> float:
        return self.dvymax

    def set_dvymax(self, dvymax: float) -> None:
        self.dvymax = float(dvymax)

    def get_dvymin(self) -> float:
        return self.dvymin

    def set_dvymin(self, dvymin: float) -> None:
        self.dvymin = float(dvymin)

    def get_dvzmax(self) -> float:
        return self.dvzmax

    def set_dvzmax(self, dvzmax: float) -> None:
        self.dvzmax = float(dvzmax)

    def get_dvzmin(self) -> float:
        return self.dvzmin

    def set_dvzmin(self, dvzmin: float) -> None:
        self.dvzmin = float(dvzmin)

    def get_dsumg(self) -> int:
        return self.dsumg

    def set_dsumg(self, dsumg: int) -> None:
        self.dsumg = int(dsumg)

    def get_dn(self) -> int:
        return self.dn

    def set_dn(self, dn: int) -> None:
        self.dn = int(dn)

    def get_dnx(self) -> int:
        return self.dnx

    def set_dnx(self, dnx: int) -> None:
        self.dnx = int(dnx)

    def get_dny(self) -> int:
        return self.dny

    def set_dny(self, dny: int) -> None:
        self.dny = int(dny)

    def get_add(self) -> int:
        return self.add

    def set_add(self, add: int) -> None:
        self.add = int(add)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TrackingParams):
            return NotImplemented
        return all(getattr(self, f) == getattr(other, f) for f in self._FIELDS)

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]


class SequenceParams:
    """Image base names per camera and the inclusive frame range (``sequence.par``).

    Arguments (all optional, but either num_cams or image_base required):
    num_cams - number of cameras used in the scene.
    image_base - a list of image base names, to which the frame number is added.
    frame_range - (first, last)
    """

    def __init__(
        self,
        num_cams: int | None = None,
        image_base: Sequence[str] | None = None,
        frame_range: tuple[int, int] | None = None,
    ) -> None:
        if image_base is not None:
            self._names = [fspath(n) for n in image_base]
        elif num_cams is not None:
            self._names = [""] * int(num_cams)
        else:
            raise ValueError("SequenceParams requires either num_cams or image_base")
        self._first, self._last = (0, 0) if frame_range is None else map(int, frame_range)

    def _num_cams(self) -> int:
        return len(self._names)

    def get_first(self) -> int:
        return self._first

    def set_first(self, first: int) -> None:
        self._first = int(first)

    def get_last(self) -> int:
        return self._last

    def set_last(self, last: int) -> None:
        self._last = int(last)

    def read_sequence_par(self, filename: Any, num_cams: int) -> None:
        """Read sequence parameters from a text file.

        Arguments:
            filename: path to the parameter file
            num_cams: number of cameras
        """
        names, first, last = _openptv.read_sequence_par(fspath(filename), int(num_cams))
        self._names, self._first, self._last = list(names), first, last

    def get_img_base_name(self, cam: int) -> str:
        """Get image base name of camera #cam."""
        return self._names[_cam_index(cam, len(self._names))]

    def set_img_base_name(self, cam: int, new_img_name: str) -> None:
        self._names[_cam_index(cam, len(self._names))] = fspath(new_img_name)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SequenceParams):
            return NotImplemented
        return (self._names, self._first, self._last) == (
            other._names,
            other._first,
            other._last,
        )

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]


def _cam_index(cam: int, n: int) -> int:
    cam = int(cam)
    if not 0 <= cam < n:
        raise IndexError(f"camera {cam} out of range 0..{n - 1}")
    return cam


class VolumeParams:
    """Observation volume and correspondence criteria (``criteria.par``).

    Accepted keyword arguments:
    x_span - min. and max. value of X in the search volume, (2,) array.
    z_spans - list of 2 (2,) arrays, each with min. and max. value of Z in the search volume.
    pixels_tot, pixels_x, pixels_y - min. ratio of pixel counts between a target and a
        candidate: total and per image dimension.
    ref_gray - min. ratio of sum of grey values for a target and candidate.
    epipolar_band - width of epipolar line, or the distance from the epipolar line where
        targets are taken as candidates.
    min_correlation - minimal correlation of a candidate clique.

    Unspecified values are 0 (optv leaves them uninitialised).
    """

    def __init__(
        self,
        x_span: Sequence[float] | None = None,
        z_spans: Sequence[Sequence[float]] | None = None,
        pixels_tot: float | None = None,
        pixels_x: float | None = None,
        pixels_y: float | None = None,
        ref_gray: float | None = None,
        epipolar_band: float | None = None,
        min_correlation: float | None = None,
    ) -> None:
        self._X_lay = np.zeros(2)
        self._Zmin_lay = np.zeros(2)
        self._Zmax_lay = np.zeros(2)
        self._cn = self._cnx = self._cny = self._csumg = self._eps0 = self._corrmin = 0.0
        if x_span is not None:
            self.set_X_lay(x_span)
        if z_spans is not None:
            for i, (zmin, zmax) in enumerate(z_spans):
                self._Zmin_lay[i] = zmin
                self._Zmax_lay[i] = zmax
        if pixels_tot is not None:
            self._cn = float(pixels_tot)
        if pixels_x is not None:
            self._cnx = float(pixels_x)
        if pixels_y is not None:
            self._cny = float(pixels_y)
        if ref_gray is not None:
            self._csumg = float(ref_gray)
        if epipolar_band is not None:
            self._eps0 = float(epipolar_band)
        if min_correlation is not None:
            self._corrmin = float(min_correlation)

    def _values(self) -> list[float]:
        return [
            *self._X_lay.tolist(), *self._Zmin_lay.tolist(), *self._Zmax_lay.tolist(),
            self._cn, self._cnx, self._cny, self._csumg, self._eps0, self._corrmin,
        ]  # fmt: skip

    def _set_values(self, v: Sequence[float]) -> None:
        self._X_lay[:] = v[0:2]
        self._Zmin_lay[:] = v[2:4]
        self._Zmax_lay[:] = v[4:6]
        self._cn, self._cnx, self._cny, self._csumg, self._eps0, self._corrmin = v[6:12]

    def set_X_lay(self, X_lay: Sequence[float]) -> None:
        # Element by element, as optv: a non-number element raises TypeError.
        self._X_lay[:] = [float(X_lay[0]), float(X_lay[1])]

    def get_X_lay(self, copy: bool = True) -> np.ndarray:
        return self._X_lay.copy() if copy else self._X_lay

    def set_Zmin_lay(self, Zmin_lay: Sequence[float]) -> None:
        # Element by element, as optv: a non-number element raises TypeError.
        self._Zmin_lay[:] = [float(Zmin_lay[0]), float(Zmin_lay[1])]

    def get_Zmin_lay(self, copy: bool = True) -> np.ndarray:
        return self._Zmin_lay.copy() if copy else self._Zmin_lay

    def set_Zmax_lay(self, Zmax_lay: Sequence[float]) -> None:
        # Element by element, as optv: a non-number element raises TypeError.
        self._Zmax_lay[:] = [float(Zmax_lay[0]), float(Zmax_lay[1])]

    def get_Zmax_lay(self, copy: bool = True) -> np.ndarray:
        return self._Zmax_lay.copy() if copy else self._Zmax_lay

    def set_cn(self, cn: float) -> None:
        self._cn = float(cn)

    def get_cn(self) -> float:
        return self._cn

    def set_cnx(self, cnx: float) -> None:
        self._cnx = float(cnx)

    def get_cnx(self) -> float:
        return self._cnx

    def set_cny(self, cny: float) -> None:
        self._cny = float(cny)

    def get_cny(self) -> float:
        return self._cny

    def set_csumg(self, csumg: float) -> None:
        self._csumg = float(csumg)

    def get_csumg(self) -> float:
        return self._csumg

    def set_eps0(self, eps0: float) -> None:
        self._eps0 = float(eps0)

    def get_eps0(self) -> float:
        return self._eps0

    def set_corrmin(self, corrmin: float) -> None:
        self._corrmin = float(corrmin)

    def get_corrmin(self) -> float:
        return self._corrmin

    def read_volume_par(self, filename: Any) -> None:
        """Read volume parameters from a text file.

        Arguments:
            filename: path to the parameter file
        """
        self._set_values(_openptv.read_volume_par(fspath(filename)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VolumeParams):
            return NotImplemented
        return self._values() == other._values()

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]


class ControlParams:
    """Cameras, image size, pixel pitch and media (``ptv.par``).

    Arguments (all optional except num_cams):
    num_cams - number of cameras used in the scene.
    flags - a list containing name of set flags, select from 'hp', 'allcam', 'headers'.
    image_size - sequence, w,h image size in pixels.
    pixel_size - sequence, w,h pixel size in mm.
    cam_side_n, wall_ns, wall_thicks, object_side_n - see MultimediaParams
    """

    def __init__(
        self,
        num_cams: int,
        flags: Any = None,
        image_size: Sequence[int] | None = None,
        pixel_size: Sequence[float] | None = None,
        cam_side_n: float | None = None,
        wall_ns: Sequence[float] | None = None,
        wall_thicks: Sequence[float] | None = None,
        object_side_n: float | None = None,
    ) -> None:
        self._num_cams = int(num_cams)
        flags = [] if flags is None else flags
        self._hp_flag = "hp" in flags
        self._allCam_flag = "allcam" in flags
        self._tiff_flag = "headers" in flags
        self._imx, self._imy = (0, 0) if image_size is None else map(int, image_size)
        self._pix_x, self._pix_y = (0.0, 0.0) if pixel_size is None else map(float, pixel_size)
        self._chfield = 0
        self._img_base_names = [""] * self._num_cams
        self._cal_img_base_names = [""] * self._num_cams
        self._mm = MultimediaParams(
            n1=1.0 if cam_side_n is None else cam_side_n,
            n2=wall_ns,
            n3=1.0 if object_side_n is None else object_side_n,
            d=wall_thicks,
        )

    def _values(self) -> list[float]:
        return [
            float(self._imx), float(self._imy), self._pix_x, self._pix_y,
            float(self._chfield), *self._mm._values(),
        ]  # fmt: skip

    def read_control_par(self, filename: Any) -> None:
        """Read control parameters from a text file.

        Arguments:
            filename: path to the parameter file
        """
        d = _openptv.read_control_par(fspath(filename))
        self._num_cams = d["num_cams"]
        self._img_base_names = list(d["img_base_names"])
        self._cal_img_base_names = list(d["cal_img_base_names"])
        self._hp_flag = d["hp_flag"]
        self._allCam_flag = d["allcam_flag"]
        self._tiff_flag = d["tiff_flag"]
        self._imx, self._imy = d["imx"], d["imy"]
        self._pix_x, self._pix_y = d["pix_x"], d["pix_y"]
        self._chfield = d["chfield"]
        # optv re-binds the media object to the file's values.
        self._mm = MultimediaParams(n1=d["n1"], n2=[d["n2"]], n3=d["n3"], d=[d["d"]])

    def get_num_cams(self) -> int:
        return self._num_cams

    def get_hp_flag(self) -> bool:
        return self._hp_flag

    def set_hp_flag(self, hp_flag: Any) -> None:
        self._hp_flag = bool(hp_flag)

    def get_allCam_flag(self) -> bool:
        return self._allCam_flag

    def set_allCam_flag(self, allCam_flag: Any) -> None:
        self._allCam_flag = bool(allCam_flag)

    def get_tiff_flag(self) -> bool:
        return self._tiff_flag

    def set_tiff_flag(self, tiff_flag: Any) -> None:
        self._tiff_flag = bool(tiff_flag)

    def get_image_size(self, copy: bool = True) -> tuple[int, int]:
        return (self._imx, self._imy)

    def set_image_size(self, image_dims_tuple: Sequence[int]) -> None:
        self._imx, self._imy = (int(v) for v in image_dims_tuple)

    def get_pixel_size(self, copy: bool = True) -> tuple[float, float]:
        return (self._pix_x, self._pix_y)

    def set_pixel_size(self, pixel_size_tuple: Sequence[float]) -> None:
        self._pix_x, self._pix_y = (float(v) for v in pixel_size_tuple)

    def get_chfield(self) -> int:
        return self._chfield

    def set_chfield(self, chfield: int) -> None:
        """Any code, as optv: 0 frame, 1 odd field, 2 even field; liboptv uses any other
        code as it is, which acts as 0 (a full frame)."""
        self._chfield = int(chfield)

    def get_img_base_name(self, cam: int) -> str:
        """Get image base name of camera #cam."""
        return self._img_base_names[_cam_index(cam, self._num_cams)]

    def set_img_base_name(self, cam: int, new_img_name: str) -> None:
        self._img_base_names[_cam_index(cam, self._num_cams)] = fspath(new_img_name)

    def get_cal_img_base_name(self, cam: int) -> str:
        """Get calibration image base name of camera #cam."""
        return self._cal_img_base_names[_cam_index(cam, self._num_cams)]

    def set_cal_img_base_name(self, cam: int, new_img_name: str) -> None:
        self._cal_img_base_names[_cam_index(cam, self._num_cams)] = fspath(new_img_name)

    def get_multimedia_params(self) -> MultimediaParams:
        """The media object (shared: changing it changes these parameters)."""
        return self._mm

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ControlParams):
            return NotImplemented
        keys = (
            "_num_cams", "_hp_flag", "_allCam_flag", "_tiff_flag", "_imx", "_imy",
            "_pix_x", "_pix_y", "_chfield", "_img_base_names", "_cal_img_base_names",
        )  # fmt: skip
        return all(getattr(self, k) == getattr(other, k) for k in keys) and self._mm == other._mm

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]


class TargetParams:
    """Particle detection thresholds (``targ_rec.par`` / ``detect_plate.par``).

    Arguments (all optional):
    discont - maximum discontinuity parameter.
    gvthresh - sequence, per-camera grey-level threshold beneath which a pixel is not
        considered. Currently limited to 4 cameras.
    pixel_count_bounds - tuple, min and max number of pixels in a target.
    xsize_bounds, ysize_bounds - each a tuple, min and max size of target in the
        respective dimension.
    min_sum_grey - minimal sum of grey values in a target.
    cross_size - legacy parameter, don't use.
    """

    def __init__(
        self,
        discont: int = 0,
        gvthresh: Sequence[int] | None = None,
        pixel_count_bounds: tuple[int, int] = (0, 1000),
        xsize_bounds: tuple[int, int] = (0, 100),
        ysize_bounds: tuple[int, int] = (0, 100),
        min_sum_grey: int = 0,
        cross_size: int = 2,
    ) -> None:
        self._gvthres = np.zeros(4, dtype=np.int32)
        if gvthresh is not None:
            self.set_grey_thresholds(gvthresh)
        self._discont = int(discont)
        self.set_pixel_count_bounds(pixel_count_bounds)
        self.set_xsize_bounds(xsize_bounds)
        self.set_ysize_bounds(ysize_bounds)
        self._sumg_min = int(min_sum_grey)
        self._cr_sz = int(cross_size)

    def _values(self) -> list[int]:
        """gvthres[4], discont, nnmin, nnmax, nxmin, nxmax, nymin, nymax, sumg_min, cr_sz."""
        return [
            *self._gvthres.tolist(), self._discont, self._nnmin, self._nnmax,
            self._nxmin, self._nxmax, self._nymin, self._nymax, self._sumg_min, self._cr_sz,
        ]  # fmt: skip

    def get_max_discontinuity(self) -> int:
        return self._discont

    def set_max_discontinuity(self, discont: int) -> None:
        self._discont = int(discont)

    def get_grey_thresholds(self, num_cams: int = 4, copy: bool = True) -> np.ndarray:
        """Get the first ``num_cams`` (up to 4; more raises ValueError) per-camera
        grey-level thresholds (int32)."""
        if num_cams > 4:
            raise ValueError("Can't get more than 4 grey-level thresholds.")
        a = self._gvthres[:num_cams]
        return a.copy() if copy else a

    def set_grey_thresholds(self, gvthresh: Sequence[int]) -> None:
        """Arguments: gvthresh - a sequence of at most 4 ints."""
        if len(gvthresh) > 4:
            raise ValueError("Can't store more than 4 grey-level thresholds.")
        self._gvthres[: len(gvthresh)] = np.asarray(gvthresh, dtype=np.int32)

    def get_pixel_count_bounds(self) -> tuple[int, int]:
        """Returns a tuple (min, max) pixels per target."""
        return (self._nnmin, self._nnmax)

    def set_pixel_count_bounds(self, bounds: Sequence[int]) -> None:
        self._nnmin, self._nnmax = (int(v) for v in bounds)

    def get_xsize_bounds(self) -> tuple[int, int]:
        """Returns a tuple (min, max) x size of a target."""
        return (self._nxmin, self._nxmax)

    def set_xsize_bounds(self, bounds: Sequence[int]) -> None:
        self._nxmin, self._nxmax = (int(v) for v in bounds)

    def get_ysize_bounds(self) -> tuple[int, int]:
        """Returns a tuple (min, max) y size of a target."""
        return (self._nymin, self._nymax)

    def set_ysize_bounds(self, bounds: Sequence[int]) -> None:
        self._nymin, self._nymax = (int(v) for v in bounds)

    def get_min_sum_grey(self) -> int:
        return self._sumg_min

    def set_min_sum_grey(self, min_sumg: int) -> None:
        self._sumg_min = int(min_sumg)

    def get_cross_size(self) -> int:
        return self._cr_sz

    def set_cross_size(self, cr_sz: int) -> None:
        self._cr_sz = int(cr_sz)

    def read(self, inp_filename: Any) -> None:
        """Reads target recognition parameters from a legacy .par file: gvthres[0..4],
        discont, nnmin, nnmax, nxmin, nxmax, nymin, nymax, sumg_min, cr_sz."""
        gv, rest = _openptv.read_target_par(fspath(inp_filename))
        self._gvthres = np.asarray(gv, dtype=np.int32)
        (self._discont, self._nnmin, self._nnmax, self._nxmin, self._nxmax, self._nymin,
         self._nymax, self._sumg_min, self._cr_sz) = rest  # fmt: skip
