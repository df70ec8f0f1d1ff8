"""openptv.transforms / imgcoord / epipolar / orientation against optv on test_cavity's
4 cameras and the fodder calibrations.

Reference values: optv 0.3.2, called with the same inputs in the same test.
"""

from __future__ import annotations

import numpy as np
import pytest

import openptv.epipolar as oepi
import openptv.imgcoord as oimg
import openptv.orientation as oori
import openptv.transforms as otr
import optv.calibration as rcal
import optv.epipolar as repi
import optv.imgcoord as rimg
import optv.orientation as rori
import optv.transforms as rtr
import openptv.calibration as ocal
from conftest import FODDER
from helpers import cal_pair, cavity_cals, cavity_control, cavity_volume, volume_points

#: Transforms and projections are evaluated in liboptv's operation order and agree bit for
#: bit (tolerance 0). Ray tracing (epipolar curves, intersections) may differ in the last
#: bits (unit vectors: division vs liboptv's reciprocal); bounds in pixels and mm:
EPIPOLAR_TOL_PX = 1e-9
POSITION_TOL_MM = 1e-9
SKEW_TOL_MM = 1e-12


def distorted_pair():
    """A calibration with every distortion term non-zero (in both libraries)."""
    kw = dict(
        pos=np.r_[10.0, -20.0, 500.0],
        angs=np.r_[0.05, -0.1, 0.2],
        prim_point=np.r_[0.1, -0.05, 60.0],
        rad_dist=np.r_[2e-4, -3e-7, 1e-9],
        decent=np.r_[3e-5, -2e-5],
        affine=np.r_[1.0, 0.003],
        glass=np.r_[0.0, 0.0, 100.0],
    )
    return ocal.Calibration(**kw), rcal.Calibration(**kw)


def all_cal_pairs():
    pairs = [cal_pair(FODDER / "py_tests" / "calibration" / "cam1.tif.ori"), distorted_pair()]
    o, r = cavity_cals()
    return pairs + list(zip(o, r))


@pytest.mark.parametrize("fn", ["correct_arr_brown_affine", "distort_arr_brown_affine",
                                "distorted_to_flat"])  # fmt: skip
def test_distortion_functions_equal_optv(fn, rng):
    pts = rng.uniform(-8, 8, (300, 2))
    for o, r in all_cal_pairs():
        np.testing.assert_array_equal(getattr(otr, fn)(pts, o), getattr(rtr, fn)(pts, r))


def test_pixel_metric_conversions_equal_optv(rng):
    oc, rc = cavity_control()
    pix = rng.uniform(0, 1280, (300, 2))
    # Codes other than 0, 1, 2 as liboptv uses them: a full frame for the coordinates.
    for chfield in (0, 1, 2, 3, 17, -1):
        oc.set_chfield(chfield), rc.set_chfield(chfield)
        np.testing.assert_array_equal(
            otr.convert_arr_pixel_to_metric(pix, oc), rtr.convert_arr_pixel_to_metric(pix, rc)
        )
        np.testing.assert_array_equal(
            otr.convert_arr_metric_to_pixel(pix / 100, oc),
            rtr.convert_arr_metric_to_pixel(pix / 100, rc),
        )


def test_out_argument_is_filled_and_returned():
    oc, _ = cavity_control()
    out = np.zeros((2, 2))
    res = otr.convert_arr_pixel_to_metric(np.ones((2, 2)), oc, out=out)
    assert res is out and out[0, 0] != 0


@pytest.mark.parametrize("fn", ["image_coordinates", "flat_image_coordinates"])
def test_projections_equal_optv(fn, rng):
    oc, rc = cavity_control()
    pts = volume_points(rng, 400)
    for o, r in all_cal_pairs():
        np.testing.assert_array_equal(
            getattr(oimg, fn)(pts, o, oc.get_multimedia_params()),
            getattr(rimg, fn)(pts, r, rc.get_multimedia_params()),
        )


def test_epipolar_curves_match_optv(rng):
    oc, rc = cavity_control()
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    pix = rng.uniform([100, 100], [1180, 924], (15, 2))
    for i in range(4):
        for j in range(4):
            if i == j:
                continue
            for p in pix:
                a = oepi.epipolar_curve(p, ocs[i], ocs[j], 5, oc, ov)
                b = repi.epipolar_curve(p, rcs[i], rcs[j], 5, rc, rv)
                assert a.shape == b.shape == (5, 2)
                np.testing.assert_allclose(a, b, rtol=0, atol=EPIPOLAR_TOL_PX)


def cavity_flat_targets(rng, n):
    """Flat coordinates (n, 4, 2) of n volume points in the 4 cavity cameras, computed by
    optv (projection -> pixel -> metric -> flat)."""
    _, rc = cavity_control()
    _, rcs = cavity_cals()
    pts = volume_points(rng, n)
    flat = np.empty((n, 4, 2))
    for k, cal in enumerate(rcs):
        met = rimg.image_coordinates(pts, cal, rc.get_multimedia_params())
        pix = rtr.convert_arr_metric_to_pixel(met, rc)
        flat[:, k] = rtr.distorted_to_flat(rtr.convert_arr_pixel_to_metric(pix, rc), cal)
    return pts, flat


def test_point_positions_match_optv(rng):
    oc, rc = cavity_control()
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    pts, flat = cavity_flat_targets(rng, 300)
    flat[::7, 2, 0] = -1e10  # some points without camera 3 (COORD_UNUSED)
    a, ar = oori.point_positions(flat, oc, ocs, ov)
    b, br = rori.point_positions(flat, rc, rcs, rv)
    np.testing.assert_allclose(a, b, rtol=0, atol=POSITION_TOL_MM)
    np.testing.assert_allclose(ar, br, rtol=0, atol=SKEW_TOL_MM)
    # and the points come back (within the geometry's accuracy, spec 5.9: ~1e-4 mm)
    np.testing.assert_allclose(a, pts, rtol=0, atol=1e-3)


def test_single_camera_point_positions_match_optv(rng):
    oc, rc = cavity_control()
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    _, flat = cavity_flat_targets(rng, 50)
    a, ar = oori.point_positions(flat[:, :1].copy(), oc, ocs[:1], ov)
    b, br = rori.point_positions(flat[:, :1].copy(), rc, rcs[:1], rv)
    np.testing.assert_allclose(a, b, rtol=0, atol=POSITION_TOL_MM)
    np.testing.assert_array_equal(ar, br)


def test_dumbbell_target_func_matches_optv():
    """Spec 5.9: the fodder dumbbell cameras, points (+-17.5, 42, 0), all air."""
    import openptv.parameters as opar
    import optv.parameters as rpar

    ocs, rcs = [], []
    for i in range(1, 5):
        o, r = cal_pair(FODDER / "py_tests" / "dumbbell" / f"cam{i}.tif.ori")
        ocs.append(o), rcs.append(r)
    oc = opar.ControlParams(4, cam_side_n=1, wall_ns=[1.0], wall_thicks=[1.0], object_side_n=1)
    rc = rpar.ControlParams(4, cam_side_n=1, wall_ns=[1.0], wall_thicks=[1.0], object_side_n=1)
    pts = np.array([[-17.5, 42, 0], [17.5, 42, 0]])
    targets = np.empty((2, 4, 2))
    for k in range(4):
        targets[:, k] = rimg.flat_image_coordinates(pts, rcs[k], rc.get_multimedia_params())
    targets[0, 0] += 0.1  # make the value non-trivial
    for length, weight in [(35.0, 0.0), (35.0, 1.0), (25.0, 1.0)]:
        a = oori.dumbbell_target_func(targets, oc, ocs, length, weight)
        b = rori.dumbbell_target_func(targets, rc, rcs, length, weight)
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12)


def test_input_errors_like_optv():
    oc, rc = cavity_control()
    o, r = cal_pair(FODDER / "py_tests" / "calibration" / "cam1.tif.ori")
    cases = [
        (lambda m, c, cal: m.convert_arr_pixel_to_metric(np.zeros((3, 3)), c), "transforms"),
        (lambda m, c, cal: m.convert_arr_pixel_to_metric([[1.0, 2.0]], c), "transforms"),
        (lambda m, c, cal: m.convert_arr_pixel_to_metric(np.zeros((3, 2), int), c), "transforms"),
        (lambda m, c, cal: m.distorted_to_flat(np.zeros((3, 3)), cal), "transforms"),
        (lambda m, c, cal: m.image_coordinates(np.zeros((3, 2)), cal, c.get_multimedia_params()), "imgcoord"),
        (lambda m, c, cal: m.image_coordinates(np.zeros((3, 3)), cal, c.get_multimedia_params(),
                                               output=np.zeros((2, 2))), "imgcoord"),  # fmt: skip
    ]
    mods = {"transforms": (otr, rtr), "imgcoord": (oimg, rimg)}
    for f, modname in cases:
        om, rm = mods[modname]
        with pytest.raises(Exception) as re_:
            f(rm, rc, r)
        with pytest.raises(Exception) as oe:
            f(om, oc, o)
        assert type(oe.value) is type(re_.value)
        assert str(oe.value) == str(re_.value)


def test_zero_principal_distance_is_accepted_like_optv(rng, tmp_path):
    """optv accepts cc = 0 (every point projects onto the principal point); so does openptv,
    set, read from an .ori, and projected (`openptv check` is where cc = 0 is refused)."""
    oc, rc = cavity_control()
    ocs, rcs = cavity_cals()
    o, r = ocs[0], rcs[0]
    pp = o.get_primary_point()
    pp[2] = 0.0
    o.set_primary_point(pp), r.set_primary_point(pp)
    pts = volume_points(rng, 50)
    for fn in ("image_coordinates", "flat_image_coordinates"):
        a = getattr(oimg, fn)(pts, o, oc.get_multimedia_params())
        b = getattr(rimg, fn)(pts, r, rc.get_multimedia_params())
        np.testing.assert_array_equal(a, b, err_msg=fn)
    o.write(str(tmp_path / "c.ori"), str(tmp_path / "c.addpar"))
    back_o, back_r = ocal.Calibration(), rcal.Calibration()
    back_o.from_file(str(tmp_path / "c.ori"), str(tmp_path / "c.addpar"))
    back_r.from_file(str(tmp_path / "c.ori").encode(), str(tmp_path / "c.addpar").encode())
    assert back_o.get_primary_point()[2] == back_r.get_primary_point()[2] == 0.0
    np.testing.assert_array_equal(
        oimg.image_coordinates(pts, back_o, oc.get_multimedia_params()),
        rimg.image_coordinates(pts, back_r, rc.get_multimedia_params()),
    )