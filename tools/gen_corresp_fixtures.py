#!/usr/bin/env python3
"""Reference fixtures for the correspondence tests, made with liboptv 0.3.2 (optv on PyPI).

usage: /work/venv-optv/bin/python tools/gen_corresp_fixtures.py   (from the repository root)

Writes crates/openptv/tests/fixtures/corresp/<case>/:
  control.par, criteria.par     parameters of the case (4- 3- or 2-camera)
  calN.ori, calN.addpar         calibrations (copies)
  camN_targets                  input targets (liboptv's _targets layout; cavity cases read
                                data/test_cavity/reference_liboptv/detect/ instead)
  rt_is                         optv's result in liboptv's rt_is layout (pyptv's sequence
                                step: correspondences, then point_positions of the cliques)
  tnr                           per camera one line: the tnr column after correspondences
  counts                        optv's match counts per clique size, largest first

Cases:
  grid4_*      liboptv's test scene (py_bind/test/test_corresp.py, check_correspondences.c):
               a 4x4 grid at z = 0, 10 mm spacing, seen by sym_cam1..4 (n2 = n3 = 1.0001),
               targets n=25 nx=ny=5 sumg=10, odd cameras numbered in reverse;
               4cam, 3cam (cams 1-3), 2cam (cams 1-2, Z limited to +-1 as in the C test),
               4cam_dark2 (camera 2 "darkened": n=nx=ny=sumg=0 -> triplets only).
  cavity_*     data/test_cavity frames 10000/10001 from reference_liboptv/detect/*_targets
               (the written, 4-decimal targets): 4cam (all five frames), cams12, cams123.
"""
import shutil
from pathlib import Path
import numpy as np
from optv.parameters import ControlParams, VolumeParams
from optv.calibration import Calibration
from optv.tracking_framebuf import read_targets, TargetArray
from optv.correspondences import MatchedCoords, correspondences
from optv.orientation import point_positions
from optv.imgcoord import image_coordinates
from optv.transforms import convert_arr_metric_to_pixel

root = Path(__file__).resolve().parent.parent
fodder = Path("/work/shared/datasets/liboptv_fodder/py_tests")
out_root = root / "crates/openptv/tests/fixtures/corresp"
cavity = root / "data/test_cavity"


def control_text(n, names, imx, imy, pix, n1, n2, n3, d, all_cam=0):
    lines = [str(n)]
    for k in range(n):
        lines += [f"img/cam{k + 1}.", f"cal{k + 1}"]
    lines += ["1", str(all_cam), "1", str(imx), str(imy), repr(pix), repr(pix), "0",
              repr(n1), repr(n2), repr(n3), repr(d)]
    return "\n".join(lines) + "\n"


def volume_text(v):
    # criteria.par order: X_lay[0] Zmin[0] Zmax[0] X_lay[1] Zmin[1] Zmax[1] cnx cny cn csumg corrmin eps0
    x, zmin, zmax = v["x"], v["zmin"], v["zmax"]
    vals = [x[0], zmin[0], zmax[0], x[1], zmin[1], zmax[1], v["cnx"], v["cny"], v["cn"],
            v["csumg"], v["corrmin"], v["eps0"]]
    return "\n".join(repr(float(a)) for a in vals) + "\n"


def write_targets(path, targs):
    with open(path, "w") as f:
        f.write(f"{len(targs)}\n")
        for t in targs:
            x, y = t.pos()
            n, nx, ny = t.count_pixels()
            f.write("%4d %9.4f %9.4f %5d %5d %5d %5d %5d\n"
                    % (t.pnr(), x, y, n, nx, ny, t.sum_grey_value(), t.tnr()))


def run_case(name, d, ori_add, targs, frames=None, write_inputs=True):
    """d: case folder (already holding control.par/criteria.par); ori_add: list of (ori, addpar)
    paths; targs: per frame, per camera TargetArray (frames=None: single frame)."""
    cpar = ControlParams(len(ori_add)); cpar.read_control_par(str(d / "control.par"))
    vpar = VolumeParams(); vpar.read_volume_par(str(d / "criteria.par"))
    cals = []
    for k, (o, a) in enumerate(ori_add):
        shutil.copy(o, d / f"cal{k + 1}.ori"); shutil.copy(a, d / f"cal{k + 1}.addpar")
        c = Calibration(); c.from_file(str(d / f"cal{k + 1}.ori").encode(), str(d / f"cal{k + 1}.addpar").encode())
        cals.append(c)
    n = len(cals)
    for fr, tlist in (frames or {None: targs}).items():
        sfx = "" if fr is None else f".{fr}"
        for k, t in enumerate(tlist):
            if write_inputs:
                write_targets(d / f"cam{k + 1}{sfx}_targets", t)
        mcs = [MatchedCoords(t, cpar, c) for t, c in zip(tlist, cals)]
        _, corresp, _ = correspondences(tlist, mcs, cals, vpar, cpar)
        counts = [c.shape[1] for c in corresp]
        sc = np.concatenate(corresp, axis=1)
        flat = np.array([m.get_by_pnrs(cc) for m, cc in zip(mcs, sc)])
        pos, _ = point_positions(flat.transpose(1, 0, 2), cpar, cals, vpar)
        pc = sc if n >= 4 else np.vstack([sc, -np.ones((4 - n, sc.shape[1]), dtype=sc.dtype)])
        with open(d / f"rt_is{sfx}", "w") as f:
            f.write(f"{pos.shape[0]}\n")
            for k, pt in enumerate(pos):
                f.write("%4d %9.3f %9.3f %9.3f %4d %4d %4d %4d\n" % ((k + 1,) + tuple(pt) + tuple(pc[:, k])))
        with open(d / f"tnr{sfx}", "w") as f:
            for t in tlist:
                f.write(" ".join(str(x.tnr()) for x in t) + "\n")
        (d / f"counts{sfx}").write_text(" ".join(map(str, counts)) + "\n")
        print(name, fr, "counts", counts)


def grid_case(name, cams, zlim=None, dark=None):
    d = out_root / name; d.mkdir(parents=True, exist_ok=True)
    # corresp/control.par: 1280x1024, 0.017 mm; multimedia as the test: n2 = n3 = 1.0001.
    (d / "control.par").write_text(control_text(len(cams), None, 1280, 1024, 0.017, 1.0, 1.0001, 1.0001, 5.0))
    v = dict(x=(-250.0, 250.0), zmin=(-100.0, -100.0), zmax=(100.0, 100.0), cnx=0.3, cny=0.3,
             cn=0.01, csumg=0.01, corrmin=33.0, eps0=1.0)
    if zlim:
        v["zmin"] = (-zlim, -zlim); v["zmax"] = (zlim, zlim)
    (d / "criteria.par").write_text(volume_text(v))
    cpar = ControlParams(len(cams)); cpar.read_control_par(str(d / "control.par"))
    ori_add, tl = [], []
    for c in cams:
        o = fodder / f"calibration/sym_cam{c + 1}.tif.ori"; a = fodder / "calibration/cam1.tif.addpar"
        ori_add.append((o, a))
        cal = Calibration(); cal.from_file(str(o).encode(), str(a).encode())
        targs = TargetArray(16)
        for row, col in np.ndindex(4, 4):
            ix = row * 4 + col
            if c % 2:
                ix = 15 - ix
            t = targs[ix]
            p2 = image_coordinates(10 * np.array([[col, row, 0]], dtype=np.float64), cal, cpar.get_multimedia_params())
            t.set_pos(convert_arr_metric_to_pixel(p2, cpar)[0])
            t.set_pnr(ix); t.set_tnr(-1)  # as detection leaves it
            if dark is not None and c == dark:
                t.set_pixel_counts(0, 0, 0); t.set_sum_grey_value(0)
            else:
                t.set_pixel_counts(25, 5, 5); t.set_sum_grey_value(10)
        tl.append(targs)
    run_case(name, d, ori_add, tl)


def cavity_case(name, cams, frames):
    d = out_root / name; d.mkdir(parents=True, exist_ok=True)
    txt = (cavity / "parameters/ptv.par").read_text().split("\n")
    n_all = int(txt[0]); rest = txt[1 + 2 * n_all:]
    lines = [str(len(cams))]
    for k in range(len(cams)):
        lines += [f"img/cam{k + 1}.", f"cal{k + 1}"]
    (d / "control.par").write_text("\n".join(lines + rest))
    shutil.copy(cavity / "parameters/criteria.par", d / "criteria.par")
    ori_add = [(cavity / f"cal/cam{c + 1}.tif.ori", cavity / f"cal/cam{c + 1}.tif.addpar") for c in cams]
    fr = {f: [read_targets(str(cavity / f"reference_liboptv/detect/cam{c + 1}."), f) for c in cams] for f in frames}
    for tl in fr.values():
        for t in tl:
            for x in t:
                x.set_tnr(-1)
    run_case(name, d, ori_add, None, fr, write_inputs=False)


grid_case("grid4_4cam", [0, 1, 2, 3])
grid_case("grid4_4cam_dark2", [0, 1, 2, 3], dark=1)
grid_case("grid4_3cam", [0, 1, 2])
grid_case("grid4_2cam", [0, 1], zlim=1.0)
cavity_case("cavity_4cam", [0, 1, 2, 3], range(10000, 10005))
cavity_case("cavity_cams12", [0, 1], [10000, 10001])
cavity_case("cavity_cams123", [0, 1, 2], [10000, 10001])
