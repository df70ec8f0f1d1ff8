#!/usr/bin/env python3
"""Reference outputs of PyPTV 0.4.3's image-splitter plugins on optv 0.3.2, for the Rust
tests of the splitter (crates/openptv/tests/splitter.rs).

usage: VENV/bin/python tools/gen_splitter_fixtures.py [EXP_DIR] [OUT_DIR]
  VENV with optv==0.3.2, pyptv==0.4.3 (--no-deps) and what pyptv imports (numpy scipy
  imageio scikit-image traits pyyaml tqdm; tools/test_python.sh installs them).
  defaults: data/pyptv_test_splitter  data/pyptv_test_splitter/reference_pyptv

1. Sequence + tracking: a copy of EXP_DIR is run with
   pyptv.pyptv_batch_plugins.run_batch(parameters_Run1.yaml, first, last,
   tracking_plugin="ext_tracker_splitter", sequence_plugin="ext_sequence_splitter")
   (the plugins the experiment ships; `python -m pyptv.pyptv_batch_plugins` would pick the
   YAML's first listed plugin, `default`). Its `img/camK.FRAME_targets` and
   `res/rt_is|ptv_is|added.FRAME` are copied to OUT_DIR/img and OUT_DIR/res.

2. Calibration on the split calibration image (`cal_ori.img_cal_name[0]`, cut with
   pyptv.ptv.image_split(img, order=[0, 1, 3, 2]) as PyPTV's calibration window does with
   `cal_splitter`), two flows:
   - "par": as `openptv calibrate` (and tools/calibration_reference.py): per view K,
     highpass preprocess_image(view, 0, cpar, 25) when hp_flag, target_recognition with
     detect_plate.par, match_detection_to_ref from the shipped .ori with sortgrid.par's eps,
     full_calibration with orient.par's flags;
   - "pyptv_gui": as PyPTV 0.4.3's calibration window (calibration_gui.py: Detection, Sort
     grid, Orientation): preprocess_image(view, 1, cpar, 25) (3x3 lowpass first), the same
     detection, match_detection_to_ref with optv's default eps (25; the window does not read
     sortgrid.par), full_calibration.
   OUT_DIR/calibration/FLOW_camK.txt holds "ext x0 y0 z0 omega phi kappa" of the result,
   "shipped ..." of the shipped .ori, "detected N", "matched M"; FLOW_summary.txt the
   largest |result - shipped| over the views, positions (mm) and angles (rad): what liboptv
   itself reproduces of the shipped .ori.
"""
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

root = Path(__file__).resolve().parent.parent
exp = (Path(sys.argv[1]) if len(sys.argv) > 1 else root / "data/pyptv_test_splitter").resolve()
out = (Path(sys.argv[2]) if len(sys.argv) > 2 else exp / "reference_pyptv").resolve()
FIRST, LAST = 1000001, 1000005


def run_sequence_and_tracking():
    from pyptv.pyptv_batch_plugins import run_batch

    work = Path(tempfile.mkdtemp()) / "exp"
    shutil.copytree(exp, work, ignore=shutil.ignore_patterns("reference_pyptv", "res"))
    for f in (work / "img").glob("*_targets"):
        f.unlink()
    run_batch(work / "parameters_Run1.yaml", FIRST, LAST,
              tracking_plugin="ext_tracker_splitter", sequence_plugin="ext_sequence_splitter")
    for sub, pattern in (("img", "cam*_targets"), ("res", "*")):
        (out / sub).mkdir(parents=True, exist_ok=True)
        files = sorted((work / sub).glob(pattern))
        if not files:
            sys.exit(f"PyPTV wrote no {sub}/{pattern}")
        for f in files:
            shutil.copy(f, out / sub / f.name)
    shutil.rmtree(work.parent)


def calibrate_views():
    from imageio.v3 import imread
    from optv.calibration import Calibration
    from optv.image_processing import preprocess_image
    from optv.orientation import full_calibration, match_detection_to_ref
    from optv.parameters import ControlParams, TargetParams
    from optv.segmentation import target_recognition
    from pyptv.ptv import image_split

    os.chdir(exp)
    n = int(open("parameters/ptv.par").readline())
    cpar = ControlParams(n)
    cpar.read_control_par("parameters/ptv.par")
    tpar = TargetParams(n)
    tpar.read("parameters/detect_plate.par")
    lines = open("parameters/cal_ori.par").read().split()
    fixp, cal_img = lines[0], lines[1]
    oris = [lines[2 + 2 * k] for k in range(n)]
    ref = np.array([[float(v) for v in l.split()[1:4]] for l in open(fixp) if l.strip()])
    eps = int(open("parameters/sortgrid.par").read().split()[0])
    names = ["cc", "xh", "yh", "k1", "k2", "k3", "p1", "p2", "scale", "shear"]
    oflags = [int(v) for v in open("parameters/orient.par").read().split()]
    # orient.par: pnfo, cc, xh, yh, k1, k2, k3, p1, p2, scale, shear, interf
    flags = [nm for nm, f in zip(names, oflags[1:11]) if f]
    img = imread(cal_img)
    if img.ndim > 2:
        img = img[..., 0]
    views = image_split(img, order=[0, 1, 3, 2])
    (out / "calibration").mkdir(parents=True, exist_ok=True)
    for flow, filt, radius in (("par", 0, eps), ("pyptv_gui", 1, 25)):
        worst_pos, worst_ang = 0.0, 0.0
        for k in range(n):
            view = np.ascontiguousarray(views[k])
            hp = preprocess_image(view, filt, cpar, 25) if cpar.get_hp_flag() else view
            targs = target_recognition(hp, tpar, k, cpar)
            targs.sort_y()
            cal = Calibration()
            addpar = oris[k].replace(".ori", ".addpar")
            cal.from_file(oris[k], addpar)
            shipped = np.r_[cal.get_pos(), cal.get_angles()]
            s = match_detection_to_ref(cal, ref, targs, cpar, eps=radius)
            matched = sum(1 for i in range(len(s)) if s[i].pnr() == i)
            full_calibration(cal, ref, s, cpar, flags)
            got = np.r_[cal.get_pos(), cal.get_angles()]
            with open(out / "calibration" / f"{flow}_cam{k + 1}.txt", "w") as f:
                f.write("ext " + " ".join(repr(float(v)) for v in got) + "\n")
                f.write("shipped " + " ".join(repr(float(v)) for v in shipped) + "\n")
                f.write(f"detected {len(targs)}\nmatched {matched}\n")
            worst_pos = max(worst_pos, float(np.max(np.abs(got[:3] - shipped[:3]))))
            worst_ang = max(worst_ang, float(np.max(np.abs(got[3:] - shipped[3:]))))
        with open(out / "calibration" / f"{flow}_summary.txt", "w") as f:
            f.write(f"max_abs_pos_mm {worst_pos!r}\nmax_abs_angle_rad {worst_ang!r}\n")
        print(f"{flow}: liboptv reproduces the shipped .ori within {worst_pos:.3g} mm, "
              f"{worst_ang:.3g} rad")


if __name__ == "__main__":
    run_sequence_and_tracking()
    calibrate_views()
    print("written to", out)
