#!/usr/bin/env python3
"""Reference values of liboptv's geometry (optv 0.3.2 from PyPI) for the Rust tests.

Run from the repository root with the optv venv:

    /work/venv-optv/bin/python tools/gen_geometry_fixtures.py

Writes crates/openptv/tests/fixtures/geometry/:
  * cal/distorted_cavity/camN.tif.{ori,addpar}: test_cavity's cameras with random Brown +
    affine distortion and principal point shifts added (written by optv's Calibration.write),
    so that distortion is tested together with refraction;
  * <set>.txt, one per calibration set (cameras + ptv.par + criteria.par), records:
      proj  cam X Y Z  flat_x flat_y  img_x img_y  pix_x pix_y  pos_t_r pos_t_z cam_z mmf
            (flat_image_coord, img_coord, point_to_pixel, trans_Cam_Point, multimed_r_nlay)
      pix   cam px py  met_x met_y  flat_x flat_y  dist_x dist_y  vx vy vz  dx dy dz
            (pixel_to_metric, dist_to_flat tol 1e-5, flat_to_dist of that flat,
             ray_tracing of the flat point)
      epi   cam1 cam2 flat_x flat_y  xa ya xb yb      (epi_mm, criteria volume)
      epi2d cam flat_x flat_y  X Y Z                  (epi_mm_2D)
      dist  cam x y  dx dy  cx cy  ex ey  fx fy       (distort_brown_affin, correct_brown_affin,
            correct_brown_affine_exact tol 1e-5 and tol 1e4 on raw sensor mm, no xh/yh)
      chf   chfield px py  met_x met_y  xm ym  pix_x pix_y   (pixel_to_metric of a pixel and
            metric_to_pixel of a metric point with interlace mode chfield = 0, 1, 2)
      tri   mask X Y Z  (flat_x flat_y)*num_cams  res_x res_y res_z rcm
            (point_position on the flat coordinates of the cameras in `mask`, bit i = camera i;
             flat coordinates from point_to_pixel -> pixel_to_metric -> dist_to_flat tol 1e-5)
  * ori_written/<name>.{ori,addpar}: every .ori under data/ read by optv's
    Calibration.from_file and written back by Calibration.write (byte-exact writer reference).

C functions that the bindings do not expose (ray_tracing, epi_mm, multimed_r_nlay,
point_position, ...) are called through ctypes on the symbols the optv extension modules
export; the ctypes layouts are checked against the Cython API and the C unit test values of
liboptv before anything is written. Numbers are written with repr() (shortest round trip).
"""

import ctypes as C
import os
import random
import sys

import numpy as np
import optv
from optv import calibration as ocal
from optv import imgcoord, orientation, parameters, transforms

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "crates", "openptv", "tests", "fixtures", "geometry")
SEED = 20260312
N_PROJ = 30  # world points per camera
N_PIX = 20  # pixels per camera
N_TRI = 30  # points triangulated per set
COORD_UNUSED = -1e10

assert optv.__version__ == "0.3.2", optv.__version__


# ---------------------------------------------------------------- ctypes on liboptv
class Exterior(C.Structure):
    _fields_ = [(n, C.c_double) for n in ("x0", "y0", "z0", "omega", "phi", "kappa")] + [
        ("dm", (C.c_double * 3) * 3)
    ]


class Interior(C.Structure):
    _fields_ = [("xh", C.c_double), ("yh", C.c_double), ("cc", C.c_double)]


class Glass(C.Structure):
    # liboptv's calibration.h has n1, n2, n3, d after the vector (unused, never read or
    # written); the .pxd of the bindings declares only the vector.
    _fields_ = [(n, C.c_double) for n in ("vec_x", "vec_y", "vec_z", "n1", "n2", "n3", "d")]


class Ap52(C.Structure):
    # optv 0.3.2's ap_52 ends with an unused `int field` (not in the .pxd)
    _fields_ = [(n, C.c_double) for n in ("k1", "k2", "k3", "p1", "p2", "scx", "she")] + [
        ("field", C.c_int)
    ]


class MmLut(C.Structure):
    _fields_ = [
        ("origin", C.c_double * 3),
        ("nr", C.c_int),
        ("nz", C.c_int),
        ("rw", C.c_int),
        ("data", C.POINTER(C.c_double)),
    ]


class Cal(C.Structure):
    _fields_ = [
        ("ext_par", Exterior),
        ("int_par", Interior),
        ("glass_par", Glass),
        ("added_par", Ap52),
        ("mmlut", MmLut),
    ]


class MmNp(C.Structure):
    _fields_ = [
        ("nlay", C.c_int),
        ("n1", C.c_double),
        ("n2", C.c_double * 3),
        ("d", C.c_double * 3),
        ("n3", C.c_double),
    ]


class VolumePar(C.Structure):
    _fields_ = [
        ("X_lay", C.c_double * 2),
        ("Zmin_lay", C.c_double * 2),
        ("Zmax_lay", C.c_double * 2),
    ] + [(n, C.c_double) for n in ("cn", "cnx", "cny", "csumg", "eps0", "corrmin")]


class ControlPar(C.Structure):
    _fields_ = [
        ("num_cams", C.c_int),
        ("img_base_name", C.c_void_p),
        ("cal_img_base_name", C.c_void_p),
        ("hp_flag", C.c_int),
        ("allCam_flag", C.c_int),
        ("tiff_flag", C.c_int),
        ("imx", C.c_int),
        ("imy", C.c_int),
        ("pix_x", C.c_double),
        ("pix_y", C.c_double),
        ("chfield", C.c_int),
        ("mm", C.POINTER(MmNp)),
    ]


Vec3 = C.c_double * 3
Vec2 = C.c_double * 2
D = C.c_double
PD = C.POINTER(C.c_double)
lib = C.CDLL(ocal.__file__)


def proto(name, res, *args):
    f = getattr(lib, name)
    f.restype = res
    f.argtypes = list(args)
    return f


PCal = C.POINTER(Cal)
read_calibration = proto("read_calibration", PCal, C.c_char_p, C.c_char_p, C.c_char_p)
read_control_par = proto("read_control_par", C.POINTER(ControlPar), C.c_char_p)
read_volume_par = proto("read_volume_par", C.POINTER(VolumePar), C.c_char_p)
c_flat_image_coord = proto("flat_image_coord", None, Vec3, PCal, C.POINTER(MmNp), PD, PD)
c_img_coord = proto("img_coord", None, Vec3, PCal, C.POINTER(MmNp), PD, PD)
c_point_to_pixel = proto("point_to_pixel", None, Vec2, Vec3, PCal, C.POINTER(ControlPar))
c_pixel_to_metric = proto("pixel_to_metric", None, PD, PD, D, D, C.POINTER(ControlPar))
c_metric_to_pixel = proto("metric_to_pixel", None, PD, PD, D, D, C.POINTER(ControlPar))
c_dist_to_flat = proto("dist_to_flat", None, D, D, PCal, PD, PD, D)
c_flat_to_dist = proto("flat_to_dist", None, D, D, PCal, PD, PD)
c_distort = proto("distort_brown_affin", None, D, D, Ap52, PD, PD)
c_correct = proto("correct_brown_affin", None, D, D, Ap52, PD, PD)
c_correct_exact = proto("correct_brown_affine_exact", None, D, D, Ap52, PD, PD, D)
c_ray_tracing = proto("ray_tracing", None, D, D, PCal, MmNp, Vec3, Vec3)
c_epi_mm = proto(
    "epi_mm", None, D, D, PCal, PCal, C.POINTER(MmNp), C.POINTER(VolumePar), PD, PD, PD, PD
)
c_epi_mm_2d = proto("epi_mm_2D", None, D, D, PCal, C.POINTER(MmNp), C.POINTER(VolumePar), Vec3)
c_trans_cam_point = proto(
    "trans_Cam_Point", None, Exterior, MmNp, Glass, Vec3, C.POINTER(Exterior), Vec3, Vec3, Vec3
)
c_multimed_r_nlay = proto("multimed_r_nlay", D, PCal, C.POINTER(MmNp), Vec3)
c_point_position = proto(
    "point_position", D, C.POINTER(Vec2), C.c_int, C.POINTER(MmNp), C.POINTER(PCal), Vec3
)


def rel(path):
    return os.path.relpath(path, ROOT)


def two():
    return D(), D()


def flat_image_coord(pos, cal, mm):
    x, y = two()
    c_flat_image_coord(Vec3(*pos), cal, mm, C.byref(x), C.byref(y))
    return x.value, y.value


def img_coord(pos, cal, mm):
    x, y = two()
    c_img_coord(Vec3(*pos), cal, mm, C.byref(x), C.byref(y))
    return x.value, y.value


def point_to_pixel(pos, cal, cpar):
    v = Vec2()
    c_point_to_pixel(v, Vec3(*pos), cal, cpar)
    return v[0], v[1]


def pixel_to_metric(px, py, cpar):
    x, y = two()
    c_pixel_to_metric(C.byref(x), C.byref(y), px, py, cpar)
    return x.value, y.value


def metric_to_pixel(xm, ym, cpar):
    x, y = two()
    c_metric_to_pixel(C.byref(x), C.byref(y), xm, ym, cpar)
    return x.value, y.value


def dist_to_flat(x, y, cal, tol):
    a, b = two()
    c_dist_to_flat(x, y, cal, C.byref(a), C.byref(b), tol)
    return a.value, b.value


def flat_to_dist(x, y, cal):
    a, b = two()
    c_flat_to_dist(x, y, cal, C.byref(a), C.byref(b))
    return a.value, b.value


def ap_call(f, x, y, ap, *extra):
    a, b = two()
    f(x, y, ap, C.byref(a), C.byref(b), *extra)
    return a.value, b.value


def ray_tracing(x, y, cal, mm):
    X, a = Vec3(), Vec3()
    c_ray_tracing(x, y, cal, mm.contents, X, a)
    return tuple(X), tuple(a)


def epi_mm(x, y, cal1, cal2, mm, vpar):
    r = [D() for _ in range(4)]
    c_epi_mm(x, y, cal1, cal2, mm, vpar, *[C.byref(v) for v in r])
    return tuple(v.value for v in r)


def epi_mm_2d(x, y, cal, mm, vpar):
    out = Vec3()
    c_epi_mm_2d(x, y, cal, mm, vpar, out)
    return tuple(out)


def mm_factor(pos, cal, mm):
    """trans_Cam_Point then multimed_r_nlay in the glass frame, as flat_image_coord does."""
    ex_t = Exterior()
    pos_t, cp, cc = Vec3(), Vec3(), Vec3()
    c = cal.contents
    c_trans_cam_point(c.ext_par, mm.contents, c.glass_par, Vec3(*pos), C.byref(ex_t), pos_t, cp, cc)
    cal_t = Cal.from_buffer_copy(c)
    cal_t.ext_par.x0 = ex_t.x0
    cal_t.ext_par.y0 = ex_t.y0
    cal_t.ext_par.z0 = ex_t.z0
    assert not cal_t.mmlut.data, "mmlut must be unset (layout check)"
    f = c_multimed_r_nlay(C.pointer(cal_t), mm, pos_t)
    return pos_t[0], pos_t[2], ex_t.z0, f


def point_position(flats, cals, mm):
    n = len(cals)
    arr = (Vec2 * n)()
    for i, f in enumerate(flats):
        arr[i][0], arr[i][1] = (COORD_UNUSED, COORD_UNUSED) if f is None else f
    carr = (PCal * n)(*cals)
    res = Vec3()
    rcm = c_point_position(arr, n, mm, carr, res)
    return tuple(res), rcm


# ---------------------------------------------------------------- self checks
def self_check():
    """The ctypes layouts must reproduce liboptv's C test values and the Cython API."""
    cal = Cal()
    cal.ext_par.x0, cal.ext_par.y0, cal.ext_par.z0 = 0.0, 0.0, 100.0
    for i, row in enumerate([[1, 0.2, -0.3], [0.2, 1, 0], [-0.3, 0, 1]]):
        for j, v in enumerate(row):
            cal.ext_par.dm[i][j] = v
    cal.int_par.cc = 100.0
    cal.glass_par.vec_x, cal.glass_par.vec_y, cal.glass_par.vec_z = 0.0001, 0.00001, 1.0
    cal.added_par.scx = 1.0
    mm = MmNp(1, 1.0, (1.49, 0, 0), (5.0, 0, 0), 1.33)
    X, a = ray_tracing(100.0, 100.0, C.pointer(cal), C.pointer(mm))
    ref_x, ref_a = (110.406944, 88.325788, 0.988076), (0.387960, 0.310405, -0.867834)
    assert np.allclose(X, ref_x, atol=1e-6) and np.allclose(a, ref_a, atol=1e-6), (X, a)
    # check_trafo.c: shear x=y=1, scx=1, she=1 -> (0.158529, 0.540302)
    d = ap_call(c_distort, 1.0, 1.0, Ap52(0, 0, 0, 0, 0, 1, 1))
    assert np.allclose(d, (0.158529, 0.540302), atol=1e-6), d


def cython_check(set_name, ori_add, cpar_path, cals, cpar, flats_pts):
    """flat_image_coord / dist_to_flat / point_position via ctypes == via the Cython API."""
    ocp = parameters.ControlParams(len(cals))
    ocp.read_control_par(cpar_path)
    ocals = []
    for ori, add in ori_add:
        c = ocal.Calibration()
        c.from_file(ori, add)
        ocals.append(c)
    mmp = ocp.get_multimedia_params()
    pts = np.array(flats_pts, dtype=float)
    for cam, oc in enumerate(ocals):
        py = imgcoord.flat_image_coordinates(pts, oc, mmp)
        ct = np.array([flat_image_coord(p, cals[cam], cpar.contents.mm) for p in pts])
        assert np.array_equal(py, ct, equal_nan=True), (set_name, cam)
        dist = imgcoord.image_coordinates(pts, oc, mmp)
        py_flat = transforms.distorted_to_flat(dist, oc)
        ct_flat = np.array([dist_to_flat(x, y, cals[cam], 1e-5) for x, y in dist])
        assert np.array_equal(py_flat, ct_flat, equal_nan=True), (set_name, cam)
        # the by-value ap_52 argument and the struct layout behind it
        ap = cals[cam].contents.added_par
        assert np.array_equal(
            transforms.distort_arr_brown_affine(dist, oc),
            np.array([ap_call(c_distort, x, y, ap) for x, y in dist]),
        ), (set_name, cam)
        assert np.array_equal(
            transforms.correct_arr_brown_affine(dist, oc),
            np.array([ap_call(c_correct, x, y, ap) for x, y in dist]),
        ), (set_name, cam)
    if len(cals) > 1:
        targets = np.empty((len(pts), len(cals), 2))
        for cam, oc in enumerate(ocals):
            targets[:, cam] = transforms.distorted_to_flat(
                imgcoord.image_coordinates(pts, oc, mmp), oc
            )
        res, rcm = orientation.multi_cam_point_positions(targets, ocp, ocals)
        for i in range(len(pts)):
            r, d = point_position([tuple(t) for t in targets[i]], cals, cpar.contents.mm)
            assert np.array_equal(res[i], r, equal_nan=True) and (rcm[i] == d or np.isnan(d))


# ---------------------------------------------------------------- sets
def fodder(*p):
    return os.path.join(ROOT, "data", "liboptv_fodder", *p)


def cams(folder, names, with_addpar=True):
    out = []
    for n in names:
        ori = os.path.join(folder, n + ".ori")
        add = os.path.join(folder, n + ".addpar")
        out.append((ori, add if with_addpar and os.path.exists(add) else None))
    return out


def make_distorted_cavity(rng, name="distorted_cavity", unit_scale=False):
    """test_cavity's cameras with random distortion, written through optv (scx = 1 exactly
    with unit_scale: the case where optv's correction does invert its distortion)."""
    folder = os.path.join(OUT, "cal", name)
    os.makedirs(folder, exist_ok=True)
    src = os.path.join(ROOT, "data", "test_cavity", "cal")
    names = []
    for k in range(1, 5):
        c = ocal.Calibration()
        c.from_file(os.path.join(src, f"cam{k}.tif.ori"), os.path.join(src, f"cam{k}.tif.addpar"))
        pp = c.get_primary_point()
        c.set_primary_point(np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), pp[2]]))
        c.set_radial_distortion(
            np.array([rng.uniform(-3e-4, 3e-4), rng.uniform(-3e-6, 3e-6), rng.uniform(-2e-8, 2e-8)])
        )
        c.set_decentering(np.array([rng.uniform(-2e-4, 2e-4), rng.uniform(-2e-4, 2e-4)]))
        scx = 1.0 + rng.uniform(-3e-3, 3e-3)
        c.set_affine_trans(np.array([1.0 if unit_scale else scx, rng.uniform(-3e-3, 3e-3)]))
        base = os.path.join(folder, f"cam{k}.tif")
        c.write((base + ".ori").encode(), (base + ".addpar").encode())
        names.append(f"cam{k}.tif")
    return cams(folder, names)


def calibration_sets(rng):
    tc = os.path.join(ROOT, "data", "test_cavity")
    c4 = [f"cam{k}.tif" for k in range(1, 5)]
    sym = [f"sym_cam{k}.tif" for k in range(1, 5)]
    glass_par = fodder("c_tests", "parameters")  # n 1/1.49/1.33, d 5, 1280x1024
    return [
        ("test_cavity", cams(os.path.join(tc, "cal"), c4), os.path.join(tc, "parameters")),
        ("distorted_cavity", make_distorted_cavity(rng), os.path.join(tc, "parameters")),
        (
            "distorted_cavity_scx1",
            make_distorted_cavity(rng, "distorted_cavity_scx1", unit_scale=True),
            os.path.join(tc, "parameters"),
        ),
        (
            "c_test_cavity",
            cams(fodder("c_tests", "test_cavity", "cal"), c4),
            fodder("c_tests", "test_cavity", "parameters"),
        ),
        (
            "c_burgers",
            cams(fodder("c_tests", "burgers", "cal"), c4),
            fodder("c_tests", "burgers", "parameters"),
        ),
        (
            "c_cal",
            cams(fodder("c_tests", "cal"), ["cam1.tif", "cam2.tif"]),
            glass_par,
        ),
        ("c_sym_cam", cams(fodder("c_tests", "cal"), sym), glass_par),
        (
            "c_track",
            cams(fodder("c_tests", "track", "cal"), ["cam1.tif", "cam2.tif", "cam3.tif"]),
            fodder("c_tests", "track", "parameters"),
        ),
        (
            "py_burgers",
            cams(fodder("py_tests", "burgers", "cal"), c4),
            fodder("py_tests", "burgers", "parameters"),
        ),
        ("py_calibration", cams(fodder("py_tests", "calibration"), ["cam1.tif"] + sym), glass_par),
        ("py_dumbbell", cams(fodder("py_tests", "dumbbell"), c4), glass_par),
        (
            "py_single_cam",
            cams(fodder("py_tests", "single_cam", "calibration"), ["cam_1.tif"]),
            fodder("py_tests", "single_cam", "parameters"),
        ),
        ("py_track", cams(fodder("py_tests", "track", "cal"), sym), glass_par),
    ]


def f(v):
    return repr(float(v))


def finite(*vals):
    return all(np.isfinite(v) for v in vals)


def gen_set(name, ori_add, par_dir, rng):
    cpar_path = os.path.join(par_dir, "ptv.par")
    vpar_path = os.path.join(par_dir, "criteria.par")
    cpar = read_control_par(cpar_path.encode())
    vpar = read_volume_par(vpar_path.encode())
    assert cpar and vpar, name
    cals = []
    for ori, add in ori_add:
        c = read_calibration(ori.encode(), add.encode() if add else None, None)
        assert c, ori
        cals.append(c)
    mm = cpar.contents.mm
    cp = cpar.contents
    v = vpar.contents
    xlo, xhi = min(v.X_lay), max(v.X_lay)
    zlo, zhi = min(v.Zmin_lay), max(v.Zmax_lay)

    def world():
        return (rng.uniform(xlo, xhi), rng.uniform(xlo, xhi), rng.uniform(zlo, zhi))

    lines = [
        f"# optv {optv.__version__} reference values, tools/gen_geometry_fixtures.py seed {SEED}",
        f"ptv {rel(cpar_path)}",
        f"criteria {rel(vpar_path)}",
    ]
    for i, (ori, add) in enumerate(ori_add):
        lines.append(f"cam {i} {rel(ori)} {rel(add) if add else '-'}")
    skipped = 0
    check_pts = [world() for _ in range(10)]
    cython_check(name, ori_add, cpar_path, cals, cpar, check_pts)
    for cam, cal in enumerate(cals):
        for _ in range(N_PROJ):
            p = world()
            fl = flat_image_coord(p, cal, mm)
            im = img_coord(p, cal, mm)
            px = point_to_pixel(p, cal, cpar)
            r_t, z_t, cam_z, fac = mm_factor(p, cal, mm)
            vals = (*p, *fl, *im, *px, r_t, z_t, cam_z, fac)
            if not finite(*vals):
                skipped += 1
                continue
            lines.append("proj %d %s" % (cam, " ".join(map(f, vals))))
        for _ in range(N_PIX):
            pix = (rng.uniform(0, cp.imx), rng.uniform(0, cp.imy))
            met = pixel_to_metric(*pix, cpar)
            fl = dist_to_flat(*met, cal, 1e-5)
            di = flat_to_dist(*fl, cal)
            X, a = ray_tracing(*fl, cal, mm)
            vals = (*pix, *met, *fl, *di, *X, *a)
            if not finite(*vals):
                skipped += 1
                continue
            lines.append("pix %d %s" % (cam, " ".join(map(f, vals))))
            if len(cals) == 1:
                out = epi_mm_2d(*fl, cal, mm, vpar)
                lines.append("epi2d %d %s" % (cam, " ".join(map(f, (*fl, *out)))))
            for cam2 in range(len(cals)):
                if cam2 == cam:
                    continue
                e = epi_mm(*fl, cal, cals[cam2], mm, vpar)
                if not finite(*e):
                    skipped += 1
                    continue
                lines.append("epi %d %d %s" % (cam, cam2, " ".join(map(f, (*fl, *e)))))
        ap = cal.contents.added_par
        half = (cp.imx * cp.pix_x / 2, cp.imy * cp.pix_y / 2)
        for _ in range(N_PIX):
            x, y = rng.uniform(-half[0], half[0]), rng.uniform(-half[1], half[1])
            d = ap_call(c_distort, x, y, ap)
            c1 = ap_call(c_correct, x, y, ap)
            e1 = ap_call(c_correct_exact, x, y, ap, 1e-5)
            e2 = ap_call(c_correct_exact, x, y, ap, 1e4)
            vals = (x, y, *d, *c1, *e1, *e2)
            if not finite(*vals):
                skipped += 1
                continue
            lines.append("dist %d %s" % (cam, " ".join(map(f, vals))))
    saved = cp.chfield
    for chf in (0, 1, 2):
        cpar.contents.chfield = chf
        for _ in range(10):
            pix = (rng.uniform(0, cp.imx), rng.uniform(0, cp.imy))
            met = (rng.uniform(-half[0], half[0]), rng.uniform(-half[1], half[1]))
            vals = (*pix, *pixel_to_metric(*pix, cpar), *met, *metric_to_pixel(*met, cpar))
            lines.append("chf %d %s" % (chf, " ".join(map(f, vals))))
    cpar.contents.chfield = saved
    n = len(cals)
    if n > 1:
        for k in range(N_TRI):
            p = world()
            flats = []
            for cal in cals:
                pix = point_to_pixel(p, cal, cpar)
                flats.append(dist_to_flat(*pixel_to_metric(*pix, cpar), cal, 1e-5))
            if k < N_TRI // 2:
                mask = (1 << n) - 1
            else:  # a random subset of at least 2 cameras
                while True:
                    mask = rng.randrange(1, 1 << n)
                    if bin(mask).count("1") >= 2:
                        break
            used = [fl if mask >> i & 1 else None for i, fl in enumerate(flats)]
            res, rcm = point_position(used, cals, mm)
            flat_vals = [c for fl in flats for c in fl]
            vals = (*p, *flat_vals, *res, rcm)
            if not finite(*vals):
                skipped += 1
                continue
            lines.append("tri %d %s" % (mask, " ".join(map(f, vals))))
    lines.insert(1, f"# {skipped} samples skipped because optv returned NaN/inf")
    with open(os.path.join(OUT, name + ".txt"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return len(lines), skipped


def gen_ori_written():
    """Every .ori under data/ (and its .addpar, if any) through optv's reader and writer."""
    folder = os.path.join(OUT, "ori_written")
    os.makedirs(folder, exist_ok=True)
    index = []
    for base in (os.path.join(ROOT, "data", "liboptv_fodder"), os.path.join(ROOT, "data", "test_cavity")):
        for dirpath, _, files in sorted(os.walk(base)):
            for fn in sorted(files):
                if not fn.endswith(".ori"):
                    continue
                ori = os.path.join(dirpath, fn)
                add = ori[: -len(".ori")] + ".addpar"
                add = add if os.path.exists(add) else None
                c = ocal.Calibration()
                c.from_file(ori, add)
                key = rel(ori).replace("/", "__")[: -len(".ori")]
                out = os.path.join(folder, key)
                c.write((out + ".ori").encode(), (out + ".addpar").encode())
                index.append(f"{rel(ori)} {rel(add) if add else '-'} {key}")
    with open(os.path.join(folder, "index.txt"), "w") as fh:
        fh.write("# source.ori source.addpar(- = none) written-name\n" + "\n".join(index) + "\n")
    return len(index)


def main():
    os.chdir(ROOT)
    os.makedirs(OUT, exist_ok=True)
    self_check()
    rng = random.Random(SEED)
    for name, ori_add, par_dir in calibration_sets(rng):
        n, skipped = gen_set(name, ori_add, par_dir, rng)
        print(f"{name}: {n} lines, {skipped} skipped")
    print(f"ori_written: {gen_ori_written()} calibrations")


if __name__ == "__main__":
    sys.exit(main())
