"""openptv.calibration against optv.calibration: file reading, getters/setters, rotation
matrix, byte-exact writing, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import openptv.calibration as ocal
import optv.calibration as rcal
from conftest import CAVITY, all_ori_files
from helpers import cal_pair

GETTERS = [
    "get_pos",
    "get_angles",
    "get_primary_point",
    "get_radial_distortion",
    "get_decentering",
    "get_affine",
    "get_glass_vec",
]

#: Rotation matrices are computed with liboptv's formula; both use libm cos/sin, so they
#: agree to the last bit; allow 1 ulp of 1.0 in case of a different libm.
ROT_TOL = 2.3e-16


def assert_same_cal(o: ocal.Calibration, r: rcal.Calibration) -> None:
    for g in GETTERS:
        a, b = getattr(o, g)(), getattr(r, g)()
        assert a.dtype == b.dtype == np.float64, g
        assert a.shape == b.shape, g
        np.testing.assert_array_equal(a, b, err_msg=g)
    np.testing.assert_allclose(
        o.get_rotation_matrix(), r.get_rotation_matrix(), rtol=0, atol=ROT_TOL
    )


@pytest.mark.parametrize("ori", all_ori_files(), ids=lambda p: p.parent.name + "/" + p.name)
def test_from_file_matches_optv(ori):
    o, r = cal_pair(ori)
    assert_same_cal(o, r)


def test_default_and_constructor_match_optv():
    assert_same_cal(ocal.Calibration(), rcal.Calibration())
    kw = dict(
        pos=np.r_[1.0, 2, 3],
        angs=np.r_[0.1, -0.2, 0.3],
        prim_point=np.r_[0.01, -0.02, 70.0],
        rad_dist=np.r_[1e-4, -2e-6, 3e-8],
        decent=np.r_[1e-5, -2e-5],
        affine=np.r_[1.001, 0.002],
        glass=np.r_[0.0, 0.0, -125.0],
    )
    assert_same_cal(ocal.Calibration(**kw), rcal.Calibration(**kw))


def test_setters_match_optv(rng):
    o, r = ocal.Calibration(), rcal.Calibration()
    for setter, n in [
        ("set_pos", 3),
        ("set_angles", 3),
        ("set_primary_point", 3),
        ("set_radial_distortion", 3),
        ("set_decentering", 2),
        ("set_affine_trans", 2),
        ("set_glass_vec", 3),
    ]:
        v = rng.normal(size=n)
        getattr(o, setter)(v)
        getattr(r, setter)(v)
    assert_same_cal(o, r)


@pytest.mark.parametrize("ori", all_ori_files()[:6], ids=lambda p: p.name)
def test_write_is_byte_identical_to_optv(ori, tmp_path):
    o, r = cal_pair(ori)
    o.write(str(tmp_path / "o.ori"), str(tmp_path / "o.addpar"))
    r.write(str(tmp_path / "r.ori").encode(), str(tmp_path / "r.addpar").encode())
    assert (tmp_path / "o.ori").read_bytes() == (tmp_path / "r.ori").read_bytes()
    assert (tmp_path / "o.addpar").read_bytes() == (tmp_path / "r.addpar").read_bytes()
    back = ocal.Calibration()
    back.from_file(str(tmp_path / "o.ori"), str(tmp_path / "o.addpar"))
    for g in GETTERS:  # the text format keeps 8 decimals of angles, 15 of the glass
        np.testing.assert_allclose(getattr(back, g)(), getattr(o, g)(), rtol=0, atol=5e-8)


def test_write_accepts_bytes_like_optv(tmp_path):
    o = ocal.Calibration(pos=[1, 2, 3], prim_point=np.r_[0, 0, 60.0])
    o.write(str(tmp_path / "b.ori").encode(), str(tmp_path / "b.addpar").encode())
    assert (tmp_path / "b.ori").exists() and (tmp_path / "b.addpar").exists()


def test_addpar_fallback_like_optv(tmp_path):
    ori = all_ori_files()[0]
    src = ocal.Calibration()
    src.from_file(str(ori))
    src.set_radial_distortion(np.r_[1e-3, 0, 0])
    src.write(str(tmp_path / "c.ori"), str(tmp_path / "fallback.addpar"))
    o, r = ocal.Calibration(), rcal.Calibration()
    o.from_file(str(tmp_path / "c.ori"), str(tmp_path / "missing.addpar"), str(tmp_path / "fallback.addpar"))
    r.from_file(
        str(tmp_path / "c.ori").encode(),
        str(tmp_path / "missing.addpar").encode(),
        str(tmp_path / "fallback.addpar").encode(),
    )
    assert_same_cal(o, r)
    assert o.get_radial_distortion()[0] == 1e-3


def test_missing_addpar_is_no_distortion_like_optv_and_warns(tmp_path):
    from openptv.errors import LoadWarning

    ori = CAVITY / "cal" / "cam1.tif.ori"
    missing = tmp_path / "missing.addpar"
    o, r = ocal.Calibration(), rcal.Calibration()
    with pytest.warns(LoadWarning, match=r"missing\.addpar: not found; .* without distortion"):
        o.from_file(str(ori), str(missing))
    r.from_file(str(ori).encode(), str(missing).encode())  # optv prints a line
    assert_same_cal(o, r)
    np.testing.assert_array_equal(o.get_affine(), [1.0, 0.0])
    # Both names in the warning when the fallback is missing too.
    with pytest.warns(LoadWarning, match=r"missing\.addpar nor .*gone\.addpar: not found"):
        ocal.Calibration().from_file(str(ori), str(missing), str(tmp_path / "gone.addpar"))
    # No distortion file asked for: nothing to warn about.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ocal.Calibration().from_file(str(ori))
        ocal.Calibration().from_file(str(ori), str(CAVITY / "cal" / "cam1.tif.addpar"))


@pytest.mark.parametrize(
    "setter,value",
    [("set_pos", [1, 2]), ("set_angles", [1, 2]), ("set_primary_point", np.r_[1.0, 2]),
     ("set_decentering", np.r_[1.0, 2, 3])],
)  # fmt: skip
def test_wrong_lengths_raise_valueerror_like_optv(setter, value):
    with pytest.raises(ValueError) as r_err:
        getattr(rcal.Calibration(), setter)(value)
    with pytest.raises(ValueError) as o_err:
        getattr(ocal.Calibration(), setter)(value)
    assert str(o_err.value) == str(r_err.value)


def test_missing_and_malformed_ori_raise_oserror(tmp_path):
    from openptv.errors import MissingFileError, ParseError

    with pytest.raises(MissingFileError, match="nonexistent.ori"):
        ocal.Calibration().from_file(str(tmp_path / "nonexistent.ori"))
    bad = tmp_path / "bad.ori"
    bad.write_text("1 2 3\n0.1 0.2 x\n")
    with pytest.raises(ParseError, match=r"bad.ori:2: expected kappa"):
        ocal.Calibration().from_file(str(bad))
    with pytest.raises(OSError):
        ocal.Calibration().from_file(str(bad))
