"""openptv.tracking_framebuf against optv.tracking_framebuf: targets files, TargetArray,
sort_y (liboptv's quicksort, ties included), Frame."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import openptv.tracking_framebuf as ofb
import optv.tracking_framebuf as rfb
from conftest import CAVITY, FODDER

FRAME_DIR = FODDER / "py_tests" / "frame"


def tuples(ta):
    return [(t.pnr(), *t.pos(), *t.count_pixels(), t.sum_grey_value(), t.tnr()) for t in
            (ta[i] for i in range(len(ta)))]  # fmt: skip


@pytest.mark.parametrize(
    "base,frame",
    [(str(FODDER / "c_tests" / "sample_"), 42), (str(FRAME_DIR / "cam1."), 333),
     (str(FRAME_DIR / "cam1_reversed."), 333)]
    + [(str(CAVITY / "reference_liboptv" / "detect" / f"cam{c}."), f) for c in (1, 4)
       for f in (10000, 10004)],
)  # fmt: skip
def test_read_targets_matches_optv(base, frame):
    o, r = ofb.read_targets(base, frame), rfb.read_targets(base, frame)
    assert len(o) == len(r) > 0
    assert tuples(o) == tuples(r)


def test_empty_targets_file():
    o = ofb.read_targets(str(FODDER / "c_tests" / "sample_"), 1)
    assert len(o) == len(rfb.read_targets(str(FODDER / "c_tests" / "sample_"), 1)) == 0


@pytest.mark.parametrize("frame", [0, 7, 10001])
def test_write_is_byte_identical_to_optv(frame, tmp_path):
    base = str(CAVITY / "reference_liboptv" / "detect" / "cam2.")
    o, r = ofb.read_targets(base, 10002), rfb.read_targets(base, 10002)
    o.write(str(tmp_path / "o_"), frame)
    r.write(str(tmp_path / "r_").encode(), frame)
    name = f"{frame:04d}_targets" if frame else "_targets"
    assert (tmp_path / f"o_{name}").read_bytes() == (tmp_path / f"r_{name}").read_bytes()


def test_sort_y_matches_optv_including_ties(tmp_path):
    for base in [FRAME_DIR / "cam1_reversed.", CAVITY / "reference_liboptv" / "detect" / "cam3."]:
        frame = 333 if "frame" in str(base) else 10003
        o, r = ofb.read_targets(str(base), frame), rfb.read_targets(str(base), frame)
        o.sort_y(), r.sort_y()
        assert tuples(o) == tuples(r)
    # ties: many equal y values in shuffled order
    rng = np.random.default_rng(7)
    o, r = ofb.TargetArray(60), rfb.TargetArray(60)
    for i in range(60):
        y, x = float(rng.integers(0, 5)), float(i)
        for ta in (o, r):
            ta[i].set_pos((x, y))
            ta[i].set_pnr(i)
            ta[i].set_tnr(-1)
            ta[i].set_pixel_counts(i, 1, 1)  # optv's TargetArray(n) is uninitialised
            ta[i].set_sum_grey_value(i)
    o.sort_y(), r.sort_y()
    assert tuples(o) == tuples(r)


def test_target_accessors_match_optv():
    kw = dict(pnr=1, tnr=2, x=1.5, y=2.5, n=3, nx=4, ny=5, sumg=6)
    o, r = ofb.Target(**kw), rfb.Target(**kw)
    for g in ["pnr", "tnr", "pos", "count_pixels", "sum_grey_value"]:
        assert getattr(o, g)() == getattr(r, g)(), g
    for t in (o, r):
        t.set_pnr(9), t.set_tnr(8), t.set_pos((3.25, 4.5)), t.set_pixel_counts(7, 6, 5)
        t.set_sum_grey_value(99)
    for g in ["pnr", "tnr", "pos", "count_pixels", "sum_grey_value"]:
        assert getattr(o, g)() == getattr(r, g)(), g
    with pytest.raises(KeyError):
        rfb.Target(pnr=1)
    with pytest.raises(KeyError):
        ofb.Target(pnr=1)


def test_target_array_indexing_is_a_view_like_optv():
    o, r = ofb.TargetArray(3), rfb.TargetArray(3)
    o[1].set_pnr(5), r[1].set_pnr(5)
    assert o[1].pnr() == r[1].pnr() == 5
    for ta in (o, r):
        with pytest.raises(IndexError):
            ta[3]
    assert ofb.CORRES_NONE == rfb.CORRES_NONE and ofb.PT_UNUSED == rfb.PT_UNUSED


def test_frame_matches_optv(tmp_path):
    for f in FRAME_DIR.iterdir():
        shutil.copy(f, tmp_path / f.name)
    args = (4, str(tmp_path / "rt_is"), str(tmp_path / "ptv_is"), str(tmp_path / "added"),
            [str(tmp_path / f"cam{c}.") for c in range(1, 5)], 333)  # fmt: skip
    rargs = (4, *(a.encode() for a in args[1:4]), [a.encode() for a in args[4]], 333)
    o = ofb.Frame(*args)
    r = rfb.Frame(*rargs)
    np.testing.assert_array_equal(o.positions(), r.positions())
    for cam in range(4):
        np.testing.assert_array_equal(
            o.target_positions_for_camera(cam), r.target_positions_for_camera(cam)
        )


def test_missing_targets_file_is_an_oserror(tmp_path):
    from openptv.errors import MissingFileError

    with pytest.raises(MissingFileError, match="nothing0005_targets"):
        ofb.read_targets(str(tmp_path / "nothing"), 5)
