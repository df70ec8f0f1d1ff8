"""openptv.parameters against optv.parameters: .par readers, constructors, getters,
setters, comparison."""

from __future__ import annotations

import numpy as np
import pytest

import openptv.parameters as opar
import optv.parameters as rpar
from conftest import CAVITY, FODDER

CONTROL_FILES = [CAVITY / "parameters" / "ptv.par", FODDER / "py_tests" / "control_parameters" / "control.par"]


def same(a, b, what=""):
    if isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray), what
        assert a.dtype == b.dtype and a.shape == b.shape, what
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        assert type(a) is type(b), f"{what}: {type(a)} vs {type(b)}"
        assert a == b, f"{what}: {a!r} != {b!r}"


def compare_control(o, r):
    n = r.get_num_cams()
    same(o.get_num_cams(), n, "num_cams")
    for g in ["get_hp_flag", "get_allCam_flag", "get_tiff_flag", "get_image_size",
              "get_pixel_size", "get_chfield"]:  # fmt: skip
        same(getattr(o, g)(), getattr(r, g)(), g)
    for cam in range(n):
        same(o.get_img_base_name(cam), r.get_img_base_name(cam), "img_base_name")
        same(o.get_cal_img_base_name(cam), r.get_cal_img_base_name(cam), "cal_img_base_name")
    om, rm = o.get_multimedia_params(), r.get_multimedia_params()
    compare_mm(om, rm)


def compare_mm(om, rm):
    for g in ["get_nlay", "get_n1", "get_n3"]:
        same(getattr(om, g)(), getattr(rm, g)(), g)
    nlay = rm.get_nlay()  # optv leaves the unused layers uninitialised after reading
    for g in ["get_n2", "get_d"]:
        same(getattr(om, g)()[:nlay], getattr(rm, g)()[:nlay], g)


@pytest.mark.parametrize("path", CONTROL_FILES, ids=lambda p: p.name)
def test_read_control_par_matches_optv(path):
    # The fodder control.par holds chfield 17: liboptv reads it and uses it as it is.
    o, r = opar.ControlParams(1), rpar.ControlParams(1)
    o.read_control_par(str(path))
    r.read_control_par(str(path))
    compare_control(o, r)


@pytest.mark.parametrize("chfield", [3, 17, -1, 4])
def test_any_chfield_is_read_and_set_like_optv(chfield, tmp_path):
    lines = (CAVITY / "parameters" / "ptv.par").read_text().splitlines()
    chline = 1 + 2 * 4 + 3 + 4  # after num_cams, 4 x (image, cal), 3 flags, imx imy pix_x pix_y
    assert lines[chline].strip() in ("0", "1", "2")
    lines[chline] = str(chfield)
    path = tmp_path / "ptv.par"
    path.write_text("\n".join(lines) + "\n")
    o, r = opar.ControlParams(4), rpar.ControlParams(4)
    o.read_control_par(str(path))
    r.read_control_par(str(path))
    compare_control(o, r)
    assert o.get_chfield() == chfield
    o2, r2 = opar.ControlParams(4), rpar.ControlParams(4)
    o2.set_chfield(chfield), r2.set_chfield(chfield)
    same(o2.get_chfield(), r2.get_chfield(), "set_chfield")


def test_control_constructor_matches_optv():
    kw = dict(flags=["hp", "headers"], image_size=(1280, 1024), pixel_size=(0.012, 0.01),
              cam_side_n=1.0, wall_ns=[1.49], wall_thicks=[5.0], object_side_n=1.33)  # fmt: skip
    o, r = opar.ControlParams(3, **kw), rpar.ControlParams(3, **kw)
    for cam in range(3):
        for x in (o, r):
            x.set_img_base_name(cam, f"img/cam{cam}.")
            x.set_cal_img_base_name(cam, f"cal/cam{cam}")
    compare_control(o, r)
    o.set_image_size((640, 480)), r.set_image_size((640, 480))
    o.set_hp_flag(False), r.set_hp_flag(False)
    o.set_chfield(1), r.set_chfield(1)
    compare_control(o, r)


def test_control_media_object_is_shared():
    o = opar.ControlParams(1, wall_ns=[1.5], wall_thicks=[2.0])
    o.get_multimedia_params().set_n1(1.1)
    assert o.get_multimedia_params().get_n1() == 1.1
    assert o == o and not (o != o)


def test_multimedia_matches_optv():
    for kw in [{}, dict(n1=1.0, n2=[1.49], n3=1.33, d=[5.0]), dict(n2=[1.4, 1.5], d=[1.0, 2.0])]:
        compare_mm(opar.MultimediaParams(**kw), rpar.MultimediaParams(**kw))
    o, r = opar.MultimediaParams(), rpar.MultimediaParams()
    o.set_layers([1.2, 1.3], [3.0, 4.0]), r.set_layers([1.2, 1.3], [3.0, 4.0])
    o.set_n1(1.01), r.set_n1(1.01)
    o.set_n3(1.02), r.set_n3(1.02)
    compare_mm(o, r)
    a, b = rpar.MultimediaParams(n2=[1.5], d=[1.0]), rpar.MultimediaParams(n2=[1.5], d=[2.0])
    c, d = opar.MultimediaParams(n2=[1.5], d=[1.0]), opar.MultimediaParams(n2=[1.5], d=[2.0])
    assert (c == d) == (a == b) and (c == c) == (a == a)


def test_sequence_matches_optv():
    path = str(FODDER / "py_tests" / "sequence_parameters" / "sequence.par")
    for n, f in [(4, path), (4, str(CAVITY / "parameters" / "sequence.par"))]:
        o, r = opar.SequenceParams(num_cams=n), rpar.SequenceParams(num_cams=n)
        o.read_sequence_par(f, n)
        r.read_sequence_par(f, n)
        same(o.get_first(), r.get_first())
        same(o.get_last(), r.get_last())
        for cam in range(n):
            same(o.get_img_base_name(cam), r.get_img_base_name(cam))
    o = opar.SequenceParams(image_base=["a", "b"], frame_range=(3, 7))
    r = rpar.SequenceParams(image_base=["a", "b"], frame_range=(3, 7))
    same((o.get_first(), o.get_last(), o.get_img_base_name(1)),
         (r.get_first(), r.get_last(), r.get_img_base_name(1)))  # fmt: skip
    with pytest.raises(ValueError):
        rpar.SequenceParams()
    with pytest.raises(ValueError):
        opar.SequenceParams()


VOLUME_GETTERS = ["get_X_lay", "get_Zmin_lay", "get_Zmax_lay", "get_cn", "get_cnx", "get_cny",
                  "get_csumg", "get_eps0", "get_corrmin"]  # fmt: skip


def test_volume_matches_optv():
    for f in [FODDER / "py_tests" / "volume_parameters" / "volume.par", CAVITY / "parameters" / "criteria.par"]:
        o, r = opar.VolumeParams(), rpar.VolumeParams()
        o.read_volume_par(str(f))
        r.read_volume_par(str(f))
        for g in VOLUME_GETTERS:
            same(getattr(o, g)(), getattr(r, g)(), g)
    kw = dict(x_span=[-40, 40], z_spans=[[-20, 25], [-21, 26]], pixels_tot=0.02, pixels_x=0.03,
              pixels_y=0.04, ref_gray=0.05, min_correlation=33, epipolar_band=0.2)  # fmt: skip
    o, r = opar.VolumeParams(**kw), rpar.VolumeParams(**kw)
    for g in VOLUME_GETTERS:
        same(getattr(o, g)(), getattr(r, g)(), g)
    o2, r2 = opar.VolumeParams(**kw), rpar.VolumeParams(**kw)
    o2.set_eps0(0.3), r2.set_eps0(0.3)
    assert (o == o2) == (r == r2) and (o != o2) == (r != r2)


TRACK_GETTERS = ["get_dacc", "get_dangle", "get_dvxmax", "get_dvxmin", "get_dvymax", "get_dvymin",
                 "get_dvzmax", "get_dvzmin", "get_add", "get_dsumg", "get_dn", "get_dnx", "get_dny"]  # fmt: skip


def test_tracking_matches_optv():
    for f in [FODDER / "py_tests" / "tracking_parameters" / "track.par", CAVITY / "parameters" / "track.par"]:
        o, r = opar.TrackingParams(), rpar.TrackingParams()
        o.read_track_par(str(f))
        r.read_track_par(str(f))
        for g in TRACK_GETTERS:
            if g == "get_add":  # optv keeps the file's integer (9 in the fodder); the core a flag
                assert isinstance(o.get_add(), int) and o.get_add() == int(bool(r.get_add()))
                continue
            same(getattr(o, g)(), getattr(r, g)(), g)
    kw = dict(accel_lim=1.1, angle_lim=100.0, velocity_lims=[[-1, 1], [-2, 2], [-3, 3]], add_particle=1)
    o, r = opar.TrackingParams(**kw), rpar.TrackingParams(**kw)
    for g in TRACK_GETTERS[:9]:
        same(getattr(o, g)(), getattr(r, g)(), g)
    assert o == opar.TrackingParams(**kw) and r == rpar.TrackingParams(**kw)


TARGET_GETTERS = ["get_max_discontinuity", "get_grey_thresholds", "get_pixel_count_bounds",
                  "get_xsize_bounds", "get_ysize_bounds", "get_min_sum_grey", "get_cross_size"]  # fmt: skip


def test_target_params_match_optv():
    for f in [FODDER / "py_tests" / "target_parameters" / "targ_rec.par", CAVITY / "parameters" / "targ_rec.par",
              CAVITY / "parameters" / "detect_plate.par"]:  # fmt: skip
        o, r = opar.TargetParams(), rpar.TargetParams()
        o.read(str(f))
        r.read(str(f))
        for g in TARGET_GETTERS:
            same(getattr(o, g)(), getattr(r, g)(), g)
        same(o.get_grey_thresholds(2), r.get_grey_thresholds(2))
    for g in TARGET_GETTERS:
        same(getattr(opar.TargetParams(), g)(), getattr(rpar.TargetParams(), g)(), g)
    kw = dict(discont=5, gvthresh=[1, 2, 3], pixel_count_bounds=(2, 30), xsize_bounds=(1, 9),
              ysize_bounds=(3, 8), min_sum_grey=11, cross_size=3)  # fmt: skip
    for g in TARGET_GETTERS:
        same(getattr(opar.TargetParams(**kw), g)(), getattr(rpar.TargetParams(**kw), g)(), g)
    with pytest.raises(ValueError):
        rpar.TargetParams().set_grey_thresholds([1, 2, 3, 4, 5])
    with pytest.raises(ValueError):
        opar.TargetParams().set_grey_thresholds([1, 2, 3, 4, 5])


def test_malformed_par_files_name_file_and_line(tmp_path):
    from openptv.errors import MissingFileError, ParseError

    lines = (CAVITY / "parameters" / "ptv.par").read_text().splitlines()
    lines[12] = "12x0"
    bad = tmp_path / "ptv.par"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParseError, match=r"ptv.par:13: expected imx") as e:
        opar.ControlParams(4).read_control_par(str(bad))
    assert isinstance(e.value, OSError) and isinstance(e.value, ValueError)
    (tmp_path / "track.par").write_text("1\n2\n")
    with pytest.raises(ParseError, match=r"track.par:3: expected dvymin"):
        opar.TrackingParams().read_track_par(str(tmp_path / "track.par"))
    with pytest.raises(MissingFileError):
        opar.VolumeParams().read_volume_par(str(tmp_path / "nope.par"))
    with pytest.raises(IOError):
        opar.TargetParams().read(str(tmp_path / "nope.par"))
