"""openptv.image_processing / segmentation against optv on test_cavity's images: highpass
(PyPTV's preprocess_image(img, 0, cpar, 25) and other settings) and target_recognition
with targ_rec.par / detect_plate.par. Results must be identical (integer image
arithmetic, same sub-pixel centroids)."""

from __future__ import annotations

import numpy as np
import pytest

imageio = pytest.importorskip("imageio.v3")

import openptv.image_processing as oip  # noqa: E402
import openptv.parameters as opar  # noqa: E402
import openptv.segmentation as oseg  # noqa: E402
import optv.image_processing as rip  # noqa: E402
import optv.parameters as rpar  # noqa: E402
import optv.segmentation as rseg  # noqa: E402
from conftest import CAVITY  # noqa: E402
from helpers import cavity_control  # noqa: E402


def image(name):
    # Pillow decodes the LZW TIFFs without extra codecs (tifffile would need imagecodecs).
    img = imageio.imread(CAVITY / name, plugin="pillow")
    return np.ascontiguousarray(img if img.ndim == 2 else img[..., 0])


def tuples(ta):
    return [(t.pnr(), *t.pos(), *t.count_pixels(), t.sum_grey_value(), t.tnr()) for t in
            (ta[i] for i in range(len(ta)))]  # fmt: skip


@pytest.mark.parametrize("name", ["img/cam1.10000", "img/cam3.10004", "cal/cam2.tif"])
@pytest.mark.parametrize("filter_hp,dim", [(0, 25), (1, 1), (0, 5)])
def test_preprocess_image_equals_optv(name, filter_hp, dim):
    oc, rc = cavity_control()
    img = image(name)
    a = oip.preprocess_image(img, filter_hp, oc, dim)
    b = rip.preprocess_image(img, filter_hp, rc, dim)
    assert a.dtype == b.dtype == np.uint8 and a.shape == b.shape
    np.testing.assert_array_equal(a, b)


def test_preprocess_interlaced_fields_equal_optv():
    oc, rc = cavity_control()
    img = image("img/cam2.10001")
    # Codes other than 0, 1, 2 are read and used as liboptv uses them: no split (a frame).
    for chfield in (1, 2, 3, 4, 17, -1):
        oc.set_chfield(chfield), rc.set_chfield(chfield)
        np.testing.assert_array_equal(
            oip.preprocess_image(img, 0, oc, 25), rip.preprocess_image(img, 0, rc, 25)
        )


@pytest.mark.parametrize("cam", range(4))
@pytest.mark.parametrize("frame", [10000, 10003])
def test_target_recognition_equals_optv(cam, frame):
    oc, rc = cavity_control()
    otp, rtp = opar.TargetParams(), rpar.TargetParams()
    otp.read(str(CAVITY / "parameters" / "targ_rec.par"))
    rtp.read(str(CAVITY / "parameters" / "targ_rec.par"))
    img = image(f"img/cam{cam + 1}.{frame}")
    hp_o = oip.preprocess_image(img, 0, oc, 25)
    hp_r = rip.preprocess_image(img, 0, rc, 25)
    o = oseg.target_recognition(hp_o, otp, cam, oc)
    r = rseg.target_recognition(hp_r, rtp, cam, rc)
    assert len(o) == len(r) > 10
    assert tuples(o) == tuples(r)
    o.sort_y(), r.sort_y()
    assert tuples(o) == tuples(r)


def test_target_recognition_subranges_and_errors_like_optv():
    oc, rc = cavity_control()
    otp, rtp = opar.TargetParams(), rpar.TargetParams()
    otp.read(str(CAVITY / "parameters" / "detect_plate.par"))
    rtp.read(str(CAVITY / "parameters" / "detect_plate.par"))
    img = image("cal/cam1.tif")
    for sx, sy in [((300, 1280), None), (None, (200, 1024)), ((640, 1280), (512, 1024))]:
        o = oseg.target_recognition(img, otp, 0, oc, subrange_x=sx, subrange_y=sy)
        r = rseg.target_recognition(img, rtp, 0, rc, subrange_x=sx, subrange_y=sy)
        assert tuples(o) == tuples(r)
    for mod, cp, tp in [(rseg, rc, rtp), (oseg, oc, otp)]:
        with pytest.raises(ValueError, match="dimensions are not correct"):
            mod.target_recognition(img, tp, 0, cp, subrange_x=(0, 640))
    empty = np.zeros_like(img)
    assert tuples(oseg.target_recognition(empty, otp, 0, oc)) == tuples(
        rseg.target_recognition(empty, rtp, 0, rc)
    )


@pytest.mark.parametrize("name", ["img/cam1.10000", "cal/cam4.tif"])
def test_core_image_reader_equals_pillow(name):
    import openptv

    np.testing.assert_array_equal(openptv._openptv.read_image_u8(str(CAVITY / name)), image(name))
