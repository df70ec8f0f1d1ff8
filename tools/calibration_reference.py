#!/usr/bin/env python3
"""Reference calibration results from liboptv (optv 0.3.2) on test_cavity, for the Rust
differential tests in crates/openptv/tests/calibration_diff.rs.

usage: /work/venv-optv/bin/python tools/calibration_reference.py [EXP_DIR] [OUT_DIR]
  defaults: data/test_cavity  crates/openptv/tests/fixtures/calibration/test_cavity

For every camera K (1-based):
  camK.tif_targets     detections on cal/camK.tif: preprocess_image(img, 0, cpar, 25) when
                       ptv.par's hp_flag is set (as PyPTV's calibration window), then
                       target_recognition with detect_plate.par (written as liboptv does)
  sortgrid_camK.txt    match_detection_to_ref(shipped cal, calblock, detections, eps =
                       sortgrid.par): one line per calblock row: "row pnr x y"
  full_camK_<case>.txt full_calibration from the shipped .ori (case "ext": flags [];
                       other cases free more parameters) or from the perturbed start
                       ("perturbed": sortgrid + full_calibration with flags [] from the
                       perturbed .ori), lines "key values...": converged, ext (x0 y0 z0
                       omega phi kappa), int (xh yh cc), added (k1 k2 k3 p1 p2 scx she),
                       sigmabeta (20), resid (2 per used point), used (pnr per used point)
  raw_camK.txt         external_calibration from the shipped .ori with man_ori.par /
                       man_ori.dat: "converged", "ext"
Perturbation (the same in the Rust tests): cam k (0-based) s = +1 for even k, -1 for odd;
x0 += 3 s, y0 -= 3 s, z0 += 3 s (mm), omega += 0.01 s, phi -= 0.01 s, kappa += 0.01 s (rad).
"""
import os, sys
from pathlib import Path
import numpy as np
from imageio.v3 import imread
from optv.calibration import Calibration
from optv.parameters import ControlParams, TargetParams
from optv.image_processing import preprocess_image
from optv.segmentation import target_recognition
from optv.orientation import match_detection_to_ref, full_calibration, external_calibration

root = Path(__file__).resolve().parent.parent
exp = Path(sys.argv[1]) if len(sys.argv) > 1 else root / "data/test_cavity"
out = Path(sys.argv[2]) if len(sys.argv) > 2 else root / "crates/openptv/tests/fixtures/calibration/test_cavity"
out = out.resolve(); out.mkdir(parents=True, exist_ok=True)
os.chdir(exp)

CASES = {"ext": [], "ccxhyh": ["cc", "xh", "yh"], "k1k2": ["k1", "k2"],
         "affine": ["scale", "shear"], "p1p2": ["p1", "p2"]}

n_cams = int(open("parameters/ptv.par").readline())
cpar = ControlParams(n_cams); cpar.read_control_par("parameters/ptv.par")
tpar = TargetParams(n_cams); tpar.read("parameters/detect_plate.par")
lines = open("parameters/cal_ori.par").read().split()
fixp = lines[0]; oris = [lines[2 + 2 * k] for k in range(n_cams)]
imgs = [lines[1 + 2 * k] for k in range(n_cams)]
ref = np.array([[float(v) for v in l.split()[1:4]] for l in open(fixp) if l.strip()])
eps = int(open("parameters/sortgrid.par").read().split()[0])
man_nr = np.array(open("parameters/man_ori.par").read().split(), dtype=int).reshape(n_cams, 4)
man_px = np.array(open("parameters/man_ori.dat").read().split(), dtype=float).reshape(n_cams, 4, 2)

def load(k):
    c = Calibration()
    c.from_file(oris[k].encode(), oris[k].replace(".ori", ".addpar").encode())
    return c

def r(v): return " ".join(repr(float(x)) for x in np.ravel(v))

def dump_cal(f, c):
    f.write("ext " + r(np.r_[c.get_pos(), c.get_angles()]) + "\n")
    pp = c.get_primary_point()
    f.write("int " + r(pp) + "\n")
    f.write("added " + r(np.r_[c.get_radial_distortion(), c.get_decentering(), c.get_affine()]) + "\n")

def full(k, cal, sorted_t, flags, name):
    with open(out / f"full_cam{k+1}_{name}.txt", "w") as f:
        try:
            res, used, err = full_calibration(cal, ref, sorted_t, cpar, flags)
        except ValueError:
            f.write("converged 0\n"); return
        f.write("converged 1\n"); dump_cal(f, cal)
        f.write("sigmabeta " + r(err[:20]) + "\n")
        n_used = sum(1 for i in range(len(sorted_t)) if sorted_t[i].pnr() == i)
        f.write("resid " + r(res[:n_used]) + "\n")
        f.write("used " + " ".join(str(i) for i in range(len(sorted_t)) if sorted_t[i].pnr() == i) + "\n")

def perturb(cal, k):
    s = 1.0 if k % 2 == 0 else -1.0
    cal.set_pos(cal.get_pos() + np.array([3 * s, -3 * s, 3 * s]))
    cal.set_angles(cal.get_angles() + np.array([0.01 * s, -0.01 * s, 0.01 * s]))

for k in range(n_cams):
    img = imread(imgs[k])
    if img.ndim > 2: img = img[..., 0]
    hp = preprocess_image(img, 0, cpar, 25) if cpar.get_hp_flag() else img
    targs = target_recognition(hp, tpar, k, cpar)
    with open(out / f"cam{k+1}.tif_targets", "w") as f:
        f.write(f"{len(targs)}\n")
        for t in targs:
            n, nx, ny = t.count_pixels(); x, y = t.pos()
            f.write("%4d %9.4f %9.4f %5d %5d %5d %5d %5d\n" % (t.pnr(), x, y, n, nx, ny, t.sum_grey_value(), t.tnr()))
    # re-read what was written, so the Rust side starts from identical (rounded) detections
    from optv.tracking_framebuf import read_targets
    targs = read_targets(str(out / f"cam{k+1}.tif"), 0)
    cal = load(k)
    s = match_detection_to_ref(cal, ref, targs, cpar, eps=eps)
    with open(out / f"sortgrid_cam{k+1}.txt", "w") as f:
        for i in range(len(s)):
            f.write("%d %d %s %s\n" % (i, s[i].pnr(), repr(s[i].pos()[0]) if s[i].pnr() == i else "nan",
                                       repr(s[i].pos()[1]) if s[i].pnr() == i else "nan"))
    for name, flags in CASES.items():
        full(k, load(k), s, flags, name)
    pc = load(k); perturb(pc, k)
    sp = match_detection_to_ref(pc, ref, targs, cpar, eps=eps)
    full(k, pc, sp, [], "perturbed")
    rc = load(k)
    fix4 = ref[man_nr[k] - 1]
    ok = external_calibration(rc, fix4, man_px[k], cpar)
    with open(out / f"raw_cam{k+1}.txt", "w") as f:
        f.write(f"converged {int(ok)}\n"); dump_cal(f, rc)
print("written to", out)
