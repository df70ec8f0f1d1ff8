"""Camera calibration, as ``optv.calibration``.

``Calibration`` holds the exterior orientation (position, world mm; angles omega, phi, kappa,
rad), the interior orientation (principal point xh, yh and principal distance cc, mm), the
Brown distortion (k1..k3, p1, p2), the affine terms (scx, she) and the glass vector (world
mm). Files are read and written by the Rust core with liboptv's formats.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from . import _openptv
from ._util import fspath, vector
from .errors import LoadWarning

__all__ = ["Calibration"]


class Calibration:
    """A camera: pose, interior orientation, glass vector and distortion.

    All arguments are optional arrays; the default for all is zeros except ``affine``
    which defaults to ``[1, 0]``.

    Arguments:
    pos - camera external position (world position of primary point), mm.
    angs - in radians CCW around the x, y, z axes respectively.
    prim_point - position of primary point rel. image plane (xh, yh, cc), mm.
    rad_dist - 3 radial distortion parameters (k1, k2, k3).
    decent - 2 decentering parameters (p1, p2).
    affine - 2 parameters: x scale and shear (rad).
    glass - vector from the world origin to the glass, normal to it, mm.
    """

    __slots__ = ("_v",)

    def __init__(
        self,
        pos: Any = None,
        angs: Any = None,
        prim_point: Any = None,
        rad_dist: Any = None,
        decent: Any = None,
        affine: Any = None,
        glass: Any = None,
    ) -> None:
        self._v = np.zeros(19)
        self._v[14] = 1.0
        if pos is not None:
            self.set_pos(pos)
        if angs is not None:
            self.set_angles(angs)
        if prim_point is not None:
            self.set_primary_point(prim_point)
        if rad_dist is not None:
            self.set_radial_distortion(rad_dist)
        if decent is not None:
            self.set_decentering(decent)
        if affine is not None:
            self.set_affine_trans(affine)
        if glass is not None:
            self.set_glass_vec(glass)

    def _values(self) -> list[float]:
        """The 19 values in the layout of the Rust bindings."""
        return self._v.tolist()

    @classmethod
    def _from_values(cls, values: Any) -> "Calibration":
        c = cls()
        c._v = np.array(values, dtype=np.float64)
        return c

    def from_file(self, ori_file: Any, add_file: Any = None, fallback_file: Any = None) -> None:
        """Populate calibration fields from .ori and .addpar files.

        Arguments:
        ori_file - path to file containing exterior, interior and glass parameters.
        add_file - optional path to file containing distortion parameters.
        fallback_file - optional path to file used in case ``add_file`` fails to open.

        When neither distortion file can be opened, no distortion is used (as optv) and,
        where one was named, an ``openptv.errors.LoadWarning`` naming it is issued (optv
        prints "no addpar fallback used").
        Raises ``openptv.errors.FileError`` / ``ParseError`` (``OSError`` subclasses) for a
        missing or malformed ``.ori`` (optv crashes or leaves an empty object instead).
        """
        add = None
        for cand in (add_file, fallback_file):
            if cand is not None and os.path.isfile(fspath(cand)):
                add = fspath(cand)
                break
        if add is None and (add_file is not None or fallback_file is not None):
            named = " nor ".join(fspath(c) for c in (add_file, fallback_file) if c is not None)
            warnings.warn(
                f"{named}: not found; the camera is used without distortion (as liboptv)",
                LoadWarning,
                stacklevel=2,
            )
        self._v = np.array(_openptv.read_calibration(fspath(ori_file), add), dtype=np.float64)

    def write(self, filename: Any, add_file: Any) -> None:
        """Write the calibration data to disk, liboptv's formats: the .ori file (exterior,
        interior, glass) and the .addpar file (distortion). Files are written atomically.

        Arguments:
        filename - path of the .ori file.
        add_file - path of the .addpar file.
        """
        _openptv.write_calibration(
            self._values(), fspath(filename), None if add_file is None else fspath(add_file)
        )

    def set_pos(self, x_y_z_np: Any) -> None:
        """Sets exterior position (x, y, z), world mm."""
        self._v[0:3] = vector(
            x_y_z_np,
            3,
            f"Illegal array argument {x_y_z_np} for x, y, z. Expected array/list of 3 numbers",
        )

    def get_pos(self) -> np.ndarray:
        """Returns numpy array of 3 elements representing exterior's x, y, z."""
        return self._v[0:3].copy()

    def set_angles(self, o_p_k_np: Any) -> None:
        """Sets angles (omega, phi, kappa), rad; the rotation matrix follows them."""
        self._v[3:6] = vector(
            o_p_k_np,
            3,
            f"Illegal array argument {o_p_k_np} for omega, phi, kappa. "
            "Expected array/list of 3 numbers",
        )

    def get_angles(self) -> np.ndarray:
        """Returns a numpy array of 3 elements representing omega, phi, kappa."""
        return self._v[3:6].copy()

    def get_rotation_matrix(self) -> np.ndarray:
        """Returns a 3x3 numpy array that represents Exterior's rotation matrix."""
        return np.array(_openptv.rotation_matrix(*self._v[3:6].tolist()))

    def set_primary_point(self, prim_point_pos: Any) -> None:
        """Set the camera's primary point position (xh, yh, cc), mm."""
        self._v[6:9] = vector(prim_point_pos, 3, "Expected a 3-element array")

    def get_primary_point(self) -> np.ndarray:
        """Returns the primary point position (xh, yh, cc) as a 3 element array."""
        return self._v[6:9].copy()

    def set_radial_distortion(self, dist_coeffs: Any) -> None:
        """Sets the radial distortion coefficients (k1, k2, k3)."""
        self._v[9:12] = vector(dist_coeffs, 3, "Expected a 3-element array")

    def get_radial_distortion(self) -> np.ndarray:
        """Returns the radial distortion polynomial coefficients (k1, k2, k3)."""
        return self._v[9:12].copy()

    def set_decentering(self, decent: Any) -> None:
        """Sets the decentering distortion parameters (p1, p2)."""
        self._v[12:14] = vector(decent, 2, "Expected a 2-element array")

    def get_decentering(self) -> np.ndarray:
        """Returns the decentering parameters (p1, p2) as a 2 element array."""
        return self._v[12:14].copy()

    def set_affine_trans(self, affine: Any) -> None:
        """Sets the affine transform parameters (x-scale, shear) applied to the image."""
        self._v[14:16] = vector(affine, 2, "Expected a 2-element array")

    def get_affine(self) -> np.ndarray:
        """Returns the affine transform parameters (scx, she) as a 2 element array."""
        return self._v[14:16].copy()

    def set_glass_vec(self, gvec: Any) -> None:
        """Sets the glass vector: from the origin to the glass, normal to it (mm)."""
        self._v[16:19] = vector(gvec, 3, "Expected a 3-element array")

    def get_glass_vec(self) -> np.ndarray:
        """Returns the glass vector, a 3-element array."""
        return self._v[16:19].copy()

    def __repr__(self) -> str:
        return (
            f"Calibration(pos={self._v[0:3].tolist()}, angs={self._v[3:6].tolist()}, "
            f"prim_point={self._v[6:9].tolist()}, rad_dist={self._v[9:12].tolist()}, "
            f"decent={self._v[12:14].tolist()}, affine={self._v[14:16].tolist()}, "
            f"glass={self._v[16:19].tolist()})"
        )
