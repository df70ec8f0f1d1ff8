"""openptv.correspondences against optv.correspondences on test_cavity frames (liboptv's
detections in reference_liboptv/detect, y-sorted as PyPTV does): MatchedCoords, the
cliques of 4, 3 and 2 cameras, the targets' tnr, the single-camera case."""

from __future__ import annotations

import numpy as np
import pytest

import openptv.correspondences as ocor
import openptv.tracking_framebuf as ofb
import optv.correspondences as rcor
import optv.tracking_framebuf as rfb
from conftest import CAVITY
from helpers import cavity_cals, cavity_control, cavity_volume

DETECT = CAVITY / "reference_liboptv" / "detect"


def frame_targets(frame, cams):
    o = [ofb.read_targets(str(DETECT / f"cam{c + 1}."), frame) for c in cams]
    r = [rfb.read_targets(str(DETECT / f"cam{c + 1}."), frame) for c in cams]
    for t in o + r:
        t.sort_y()
    return o, r


def control_for(cams, tmp_path):
    """test_cavity's ptv.par reduced to the cameras ``cams`` (optv reads num_cams from it
    and walks that many cameras)."""
    import openptv.parameters as opar
    import optv.parameters as rpar

    lines = (CAVITY / "parameters" / "ptv.par").read_text().splitlines()
    names = [lines[1 + 2 * c : 3 + 2 * c] for c in cams]
    text = [str(len(cams))] + [n for pair in names for n in pair] + lines[9:]
    path = tmp_path / "ptv.par"
    path.write_text("\n".join(text) + "\n")
    o, r = opar.ControlParams(len(cams)), rpar.ControlParams(len(cams))
    o.read_control_par(str(path))
    r.read_control_par(str(path))
    return o, r


def tnrs(ta):
    return [ta[i].tnr() for i in range(len(ta))]


def test_matched_coords_equal_optv():
    oc, rc = cavity_control()
    ocs, rcs = cavity_cals()
    o, r = frame_targets(10002, range(4))
    for cam in range(4):
        om, rm = ocor.MatchedCoords(o[cam], oc, ocs[cam]), rcor.MatchedCoords(r[cam], rc, rcs[cam])
        (op, on), (rp, rn) = om.as_arrays(), rm.as_arrays()
        np.testing.assert_array_equal(op, rp)
        np.testing.assert_array_equal(on, rn)
        assert on.dtype == rn.dtype
        pnrs = np.array([0, 5, 3, 1], dtype=np.intp)
        np.testing.assert_array_equal(om.get_by_pnrs(pnrs), rm.get_by_pnrs(pnrs))


@pytest.mark.parametrize("frame", [10001, 10004])
@pytest.mark.parametrize("cams", [(0, 1, 2, 3), (0, 2, 3), (1, 3)])
def test_correspondences_equal_optv(frame, cams, tmp_path):
    oc, rc = control_for(cams, tmp_path)
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    ocs, rcs = [ocs[c] for c in cams], [rcs[c] for c in cams]
    o, r = frame_targets(frame, cams)
    om = [ocor.MatchedCoords(t, oc, c) for t, c in zip(o, ocs)]
    rm = [rcor.MatchedCoords(t, rc, c) for t, c in zip(r, rcs)]
    osp, osc, on = ocor.correspondences(o, om, ocs, ov, oc)
    rsp, rsc, rn = rcor.correspondences(r, rm, rcs, rv, rc)
    assert on == rn
    assert len(osp) == len(rsp) == len(cams) - 1
    for a, b in zip(osp, rsp):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    for a, b in zip(osc, rsc):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert sum(a.shape[1] for a in osp) > 50  # a real frame, not an empty match
    for a, b in zip(o, r):
        assert tnrs(a) == tnrs(b)


def test_all_cam_flag_equal_optv():
    oc, rc = cavity_control()
    oc.set_allCam_flag(True), rc.set_allCam_flag(True)
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    o, r = frame_targets(10000, range(4))
    om = [ocor.MatchedCoords(t, oc, c) for t, c in zip(o, ocs)]
    rm = [rcor.MatchedCoords(t, rc, c) for t, c in zip(r, rcs)]
    osp, osc, on = ocor.correspondences(o, om, ocs, ov, oc)
    rsp, rsc, rn = rcor.correspondences(r, rm, rcs, rv, rc)
    assert on == rn and osp[1].shape[1] == rsp[1].shape[1] == 0
    np.testing.assert_array_equal(osc[0], rsc[0])


def test_single_camera_equals_optv(tmp_path):
    oc, rc = control_for([2], tmp_path)
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    o, r = frame_targets(10003, [2])
    om, rm = [ocor.MatchedCoords(o[0], oc, ocs[2])], [rcor.MatchedCoords(r[0], rc, rcs[2])]
    for fo, fr in [(ocor.single_cam_correspondence, rcor.single_cam_correspondence)]:
        a, b = fo(o, om, ocs[2:3]), fr(r, rm, rcs[2:3])
        assert a[2] == b[2]
        np.testing.assert_array_equal(a[0][0], b[0][0])
        np.testing.assert_array_equal(a[1][0], b[1][0])
    assert tnrs(o[0]) == tnrs(r[0])
    a = ocor.correspondences(o, om, ocs[2:3], ov, oc)
    b = rcor.correspondences(r, rm, rcs[2:3], rv, rc)
    np.testing.assert_array_equal(a[1][0], b[1][0])
    assert a[2] == b[2]
