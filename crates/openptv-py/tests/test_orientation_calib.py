"""openptv.orientation's calibration functions against optv on test_cavity: sortgrid
(match_detection_to_ref), orient (full_calibration) with several flag sets and from a
perturbed start, raw_orient (external_calibration) from man_ori.par / man_ori.dat.

Detections: crates/openptv/tests/fixtures/calibration/test_cavity/camK.tif_targets
(optv 0.3.2's target_recognition on cal/camK.tif, tools/calibration_reference.py).
"""

from __future__ import annotations

import numpy as np
import pytest

import openptv.orientation as oori
import openptv.tracking_framebuf as ofb
import optv.orientation as rori
import optv.tracking_framebuf as rfb
from conftest import CAVITY, REPO
from helpers import cal_pair, cavity_control

DETECTIONS = REPO / "crates" / "openptv" / "tests" / "fixtures" / "calibration" / "test_cavity"
#: The adjustment runs the same operations as liboptv; its iterations amplify last-bit
#: differences of the projections, so results are compared to (mm, rad):
POS_TOL_MM = 1e-8
ANG_TOL_RAD = 1e-10
INT_TOL_MM = 1e-10
RESID_TOL_MM = 1e-10
SIGMA_REL_TOL = 1e-7

CASES = {"ext": [], "ccxhyh": ["cc", "xh", "yh"], "k1k2": ["k1", "k2"],
         "affine": ["scale", "shear"], "p1p2": ["p1", "p2"]}  # fmt: skip


def ref_points():
    return np.array(
        [[float(v) for v in line.split()[1:4]]
         for line in (CAVITY / "cal" / "target_on_a_side.txt").read_text().splitlines() if line.strip()]
    )  # fmt: skip


def cam_setup(k):
    o, r = cal_pair(CAVITY / "cal" / f"cam{k + 1}.tif.ori")
    base = str(DETECTIONS / f"cam{k + 1}.tif")
    return o, r, ofb.read_targets(base, 0), rfb.read_targets(base, 0)


def same_cal(o, r):
    np.testing.assert_allclose(o.get_pos(), r.get_pos(), rtol=0, atol=POS_TOL_MM)
    np.testing.assert_allclose(o.get_angles(), r.get_angles(), rtol=0, atol=ANG_TOL_RAD)
    np.testing.assert_allclose(o.get_primary_point(), r.get_primary_point(), rtol=0, atol=INT_TOL_MM)
    for g in ["get_radial_distortion", "get_decentering", "get_affine"]:
        np.testing.assert_allclose(getattr(o, g)(), getattr(r, g)(), rtol=1e-8, atol=1e-14)


@pytest.mark.parametrize("k", range(4))
def test_match_detection_to_ref_matches_optv(k):
    oc, rc = cavity_control()
    o, r, ot, rt = cam_setup(k)
    ref = ref_points()
    os_ = oori.match_detection_to_ref(o, ref, ot, oc, eps=25)
    rs = rori.match_detection_to_ref(r, ref, rt, rc, eps=25)
    assert len(os_) == len(rs) == len(ref)
    for i in range(len(ref)):
        assert os_[i].pnr() == rs[i].pnr()
        if rs[i].pnr() == i:  # optv leaves unused slots uninitialised
            assert os_[i].pos() == rs[i].pos()
            assert os_[i].count_pixels() == rs[i].count_pixels()


def perturb(cal, k):
    """As tools/calibration_reference.py: a start a few mm / 10 mrad off."""
    s = 1.0 if k % 2 == 0 else -1.0
    cal.set_pos(cal.get_pos() + np.array([3 * s, -3 * s, 3 * s]))
    cal.set_angles(cal.get_angles() + np.array([0.01 * s, -0.01 * s, 0.01 * s]))


@pytest.mark.parametrize("k", range(4))
@pytest.mark.parametrize("case", [*CASES, "perturbed"])
def test_full_calibration_matches_optv(k, case):
    oc, rc = cavity_control()
    o, r, ot, rt = cam_setup(k)
    if case == "perturbed":
        perturb(o, k), perturb(r, k)
    ref = ref_points()
    os_ = oori.match_detection_to_ref(o, ref, ot, oc, eps=25)
    rs = rori.match_detection_to_ref(r, ref, rt, rc, eps=25)
    flags = CASES.get(case, [])
    try:
        r_res, r_used, r_err = rori.full_calibration(r, ref, rs, rc, flags)
    except ValueError as e:
        with pytest.raises(ValueError) as oe:
            oori.full_calibration(o, ref, os_, oc, flags)
        assert str(oe.value).startswith(str(e))
        return
    o_res, o_used, o_err = oori.full_calibration(o, ref, os_, oc, flags)
    same_cal(o, r)
    n_used = sum(1 for i in range(len(rs)) if rs[i].pnr() == i)
    assert o_res.shape == r_res.shape and o_res.dtype == r_res.dtype
    np.testing.assert_allclose(o_res[:n_used], r_res[:n_used], rtol=0, atol=RESID_TOL_MM)
    assert o_used.dtype == r_used.dtype == np.int32
    np.testing.assert_array_equal(o_used, r_used)
    assert o_err.shape == r_err.shape == (160,)
    np.testing.assert_allclose(o_err[:20], r_err[:20], rtol=SIGMA_REL_TOL, atol=1e-15)


@pytest.mark.parametrize("k", range(4))
def test_external_calibration_matches_optv(k):
    oc, rc = cavity_control()
    o, r, _, _ = cam_setup(k)
    ref = ref_points()
    man_nr = np.array((CAVITY / "parameters" / "man_ori.par").read_text().split(), dtype=int).reshape(4, 4)
    man_px = np.array((CAVITY / "parameters" / "man_ori.dat").read_text().split(), dtype=float).reshape(4, 4, 2)
    fix4 = ref[man_nr[k] - 1]
    assert oori.external_calibration(o, fix4, man_px[k], oc) == rori.external_calibration(
        r, fix4, man_px[k], rc
    )
    same_cal(o, r)


def test_full_calibration_failure_is_a_valueerror():
    from openptv.errors import CalibrationError

    oc, _ = cavity_control()
    o, _, ot, _ = cam_setup(0)
    with pytest.raises(CalibrationError, match="Orientation iteration failed") as e:
        oori.full_calibration(o, ref_points()[:2], ot, oc, [])
    assert isinstance(e.value, ValueError)
