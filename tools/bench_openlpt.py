#!/usr/bin/env python3
"""Runs OpenLPT 2.2.4's STB (PyPI `openlpt`, its C++ core `pyopenlpt`) on an `openptv synth`
experiment in air without distortion and writes its tracks as our result files.

    /work/venv-lpt/bin/python tools/bench_openlpt.py EXP WORK [--threads 2]
        [--preprocess mean|none] [--unit-mm 1] [--openptv BIN]

Steps (all files under WORK; EXP is only read):

1. Cameras: our `.ori` (liboptv: camera coordinates c = dm^T (X - X0), sensor
   x = xh - cc c0 / c2, y = yh - cc c1 / c2 in mm; pixel u = x / pix_x + imx / 2,
   v = imy / 2 - y / pix_y) become OpenLPT PINHOLE files (OpenCV convention: c' = R X + t,
   u = fx c'0 / c'2 + cx, v = fy c'1 / c'2 + cy) with R = diag(1, -1, -1) dm^T, t = -R X0,
   fx = cc / pix_x, fy = cc / pix_y, cx = xh / pix_x + imx / 2 - 0.5,
   cy = imy / 2 - yh / pix_y - 0.5 and zero distortion (the -0.5: OpenLPT's 2D finder reports
   centres 0.5 px smaller than synth's truth pixels; measured on the first frame, asserted within
   0.1 px on round spots). Refused unless the experiment is in air (ptv.par's
   n1 = n2 = n3 = 1) and the .addpar is the identity. Checked by projecting every ground-truth
   particle of the first frame with OpenLPT's own `Camera.project`: the largest difference to
   truth's pixel positions - 0.5 must stay below 0.01 px.
2. Images: symlinked as `.tif` (OpenLPT reads TIFF by name); with `--preprocess mean`,
   OpenLPT's own preprocessing (`modules.image_preprocessing`, the GUI's "Image
   Preprocessing": mean background over the sequence subtracted).
3. Configuration (every value, with its reason, is printed and written to WORK/choices.txt).
4. `pyopenlpt.run(config)` (its output in WORK/openlpt.log), timed: wall and process cpu
   seconds of the run; the long tracks its linear-fit test cut are counted from the log.
5. OpenLPT's track CSV files become `rt_is.FRAME` / `ptv_is.FRAME` under WORK/res, scored
   with `openptv score` when `--openptv` is given.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import re
import subprocess
import sys
import time

import numpy as np


def read_ptv_par(exp):
    lines = [l.strip() for l in open(os.path.join(exp, "parameters", "ptv.par")) if l.strip()]
    n = int(lines[0])
    imgs = [lines[1 + 2 * i] for i in range(n)]
    cals = [lines[2 + 2 * i] for i in range(n)]
    rest = lines[1 + 2 * n :]
    par = dict(
        n=n,
        imgs=imgs,
        cals=cals,
        imx=int(rest[3]),
        imy=int(rest[4]),
        pix_x=float(rest[5]),
        pix_y=float(rest[6]),
        n1=float(rest[8]),
        n2=float(rest[9]),
        n3=float(rest[10]),
    )
    return par


def read_ori(path):
    v = [float(x) for x in open(path).read().split()]
    return dict(X0=np.array(v[0:3]), dm=np.array(v[6:15]).reshape(3, 3), xh=v[15], yh=v[16], cc=v[17])


def rodrigues(R):
    th = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    if th < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * math.sin(th))
    return w * th


def csv(a):
    return ",".join(repr(float(x)) for x in a)


# OpenLPT's 2D finder reports centres half a pixel lower than openptv synth's truth pixels
# (measured in `detector_offset`: median -0.496 px in both axes on plane3 300): its camera
# files are in its own pixel frame, so the principal point moves by this much.
PIXEL_SHIFT = -0.5


def write_camera(path, ori, par, unit=1.0):
    M = np.diag([1.0, -1.0, -1.0])
    R = M @ ori["dm"].T
    X0 = ori["X0"] / unit
    t = -R @ X0
    K = np.array(
        [
            [ori["cc"] / par["pix_x"], 0.0, ori["xh"] / par["pix_x"] + par["imx"] / 2 + PIXEL_SHIFT],
            [0.0, ori["cc"] / par["pix_y"], par["imy"] / 2 - ori["yh"] / par["pix_y"] + PIXEL_SHIFT],
            [0.0, 0.0, 1.0],
        ]
    )
    s = "# Camera Model: (PINHOLE/POLYNOMIAL)\nPINHOLE\n"
    s += "# Camera Calibration Error: \nNone\n# Pose Calibration Error: \nNone\n"
    s += f"# Image Size: (n_row,n_col)\n{par['imy']},{par['imx']}\n"
    s += "# Camera Matrix: \n" + "\n".join(csv(r) for r in K) + "\n"
    s += "# Distortion Coefficients: \n0,0,0,0,0\n"
    s += "# Rotation Vector: \n" + csv(rodrigues(R)) + "\n"
    s += "# Rotation Matrix: \n" + "\n".join(csv(r) for r in R) + "\n"
    s += "# Inverse of Rotation Matrix: \n" + "\n".join(csv(r) for r in R.T) + "\n"
    s += "# Translation Vector: \n" + csv(t) + "\n"
    s += "# Inverse of Translation Vector: \n" + csv(X0) + "\n"
    with open(path, "w") as f:
        f.write(s)


def read_truth(path):
    rows = [l.split() for l in open(path).read().splitlines()[1:] if l.strip()]
    return np.array([[float(x) for x in r] for r in rows])


def check_air(exp, par):
    if not (par["n1"] == par["n2"] == par["n3"] == 1.0):
        sys.exit(f"{exp}: ptv.par media {par['n1']} {par['n2']} {par['n3']}: not air")
    for cal in par["cals"]:
        ap = [float(x) for x in open(os.path.join(exp, cal + ".addpar")).read().split()]
        if ap != [0, 0, 0, 0, 0, 1, 0]:
            sys.exit(f"{exp}/{cal}.addpar: {ap}: not zero distortion")


def robust_noise(img):
    med = float(np.median(img))
    mad = float(np.median(np.abs(img - med))) * 1.4826
    return med, mad


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("exp")
    ap.add_argument("work")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--preprocess", choices=("none", "mean"), default="none")
    ap.add_argument("--openptv", help="openptv binary: score the results")
    ap.add_argument("--unit-mm", type=float, default=1.0,
                    help="OpenLPT's world unit in mm (default 1: world in mm). Its tracks are cut "
                    "where a point lies more than MAX_ERR_LINEARFIT = 0.05 world units from the "
                    "line through the last four (a compiled-in constant); a unit of k mm makes "
                    "that 0.05 k mm. Every other setting is scaled with the unit")
    a = ap.parse_args()
    exp = os.path.abspath(a.exp)
    work = os.path.abspath(a.work)
    os.makedirs(work, exist_ok=True)

    import pyopenlpt
    import cv2

    par = read_ptv_par(exp)
    check_air(exp, par)
    synth = json.load(open(os.path.join(exp, "truth", "synth.json")))
    first, last = synth["frames"]
    frames = list(range(first, last + 1))
    n = par["n"]
    seq = [l.strip() for l in open(os.path.join(exp, "parameters", "sequence.par")) if l.strip()][:n]

    # 1. cameras, checked against the ground truth with OpenLPT's projection
    camdir = os.path.join(work, "camFile")
    os.makedirs(camdir, exist_ok=True)
    truth0 = read_truth(os.path.join(exp, "truth", f"truth.{first}"))
    worst = 0.0
    for i in range(n):
        p = os.path.join(camdir, f"cam{i}.txt")
        write_camera(p, read_ori(os.path.join(exp, par["cals"][i] + ".ori")), par, a.unit_mm)
        cam = pyopenlpt.Camera(p)
        for r in truth0:
            q = cam.project(pyopenlpt.Pt3D(*(r[1:4] / a.unit_mm)))
            d = math.hypot(q[0] - PIXEL_SHIFT - r[4 + 2 * i], q[1] - PIXEL_SHIFT - r[5 + 2 * i])
            worst = max(worst, d)
    print(f"camera conversion: largest |OpenLPT projection - (truth pixel {PIXEL_SHIFT:+g})| = {worst:.2e} px "
          f"over {len(truth0)} particles x {n} cameras")
    assert worst < 0.01, f"camera conversion off by {worst} px"

    # 2. images (8-bit TIFF; OpenLPT wants .tif names)
    imgdir = os.path.join(work, "imgFile")
    os.makedirs(imgdir, exist_ok=True)
    lists = []
    for i in range(n):
        names = []
        for fr in frames:
            src = os.path.join(exp, seq[i] % fr if "%" in seq[i] else f"{seq[i]}{fr}")
            dst = os.path.join(imgdir, f"cam{i}_{fr}.tif")
            if os.path.lexists(dst):
                os.remove(dst)
            os.symlink(src, dst)
            names.append(dst)
        lp = os.path.join(imgdir, f"cam{i}ImageNames.txt")
        open(lp, "w").write("\n".join(names) + "\n")
        lists.append(lp)
    if a.preprocess == "mean":
        pre = os.path.join(work, "preprocessed")
        cmd = [sys.executable, "-c", "import sys; from modules.image_preprocessing.cli import main; "
               "sys.exit(main(sys.argv[1:]))"]
        for lp in lists:
            cmd += ["--input-list", lp]
        cmd += ["--output-dir", pre, "--background", "mean"]
        print("preprocess:", " ".join(cmd[3:]))
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        found = sorted(glob.glob(os.path.join(pre, "*.txt")))
        assert len(found) == n, found
        lists = []
        for i, lp in enumerate(found):  # its lists hold paths relative to themselves
            names = [os.path.join(pre, l.strip()) for l in open(lp) if l.strip()]
            assert len(names) == len(frames), (lp, len(names))
            ap_ = os.path.join(imgdir, f"cam{i}PreprocessedNames.txt")
            open(ap_, "w").write("\n".join(names) + "\n")
            lists.append(ap_)

    # 3. configuration
    # threshold: the background level of the images OpenLPT reads (their median) + 5 x the
    # noise, the noise from the difference of the first two recorded frames (static
    # background cancels; 1.4826 MAD / sqrt 2), largest over cameras
    def first_two(i):
        return [cv2.imread(os.path.join(imgdir, f"cam{i}_{fr}.tif"), cv2.IMREAD_UNCHANGED).astype(float)
                for fr in frames[:2]]
    noise = []
    for i, lp in enumerate(lists):
        fed = cv2.imread(open(lp).readline().strip(), cv2.IMREAD_UNCHANGED).astype(float)
        r0, r1 = first_two(i)
        noise.append((float(np.median(fed)), robust_noise(r1 - r0)[1] / math.sqrt(2)))
    thr = int(round(max(m + 5 * s for m, s in noise)))
    lo, hi = synth["volume_mm"]["lo"], synth["volume_mm"]["hi"]
    vox = (hi[0] - lo[0]) / 1000.0
    mm_per_px = par["pix_x"] * float(np.mean(
        [np.linalg.norm(read_ori(os.path.join(exp, c + ".ori"))["X0"]) for c in par["cals"]]
    )) / read_ori(os.path.join(exp, par["cals"][0] + ".ori"))["cc"]
    vol = np.prod(np.array(hi) - np.array(lo))
    spacing_mm = (vol / synth["particles"]) ** (1 / 3)
    speed = synth["max_speed_mm_per_frame"]
    sig_hi = max(synth["sigma_px"])
    if synth.get("realistic"):
        sig_hi = max(sig_hi, max(synth["realistic"]["focus_sigma_px"]))
    radius = int(math.ceil(2 * sig_hi))
    choice = [
        ("frame range", f"0,{len(frames) - 1}", "all frames of the sequence (image-list rows)"),
        ("frame rate", "1", "1 frame per time unit: velocities not used in the score"),
        ("threads", str(a.threads), "the task's setting (2-core machine)"),
        ("max intensity", "255", "8-bit images"),
        ("view volume", ",".join(f"{x:g}" for x in (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])),
         "synth's truth/synth.json volume_mm (where particles are seeded)"),
        ("voxel to mm", f"{vox:.6g}", "(xmax - xmin) / 1000, the config file's own rule"),
        ("initial search radius", f"{1.5 * speed / vox:.4g} vox",
         f"1.5 x the largest displacement ({speed} mm/frame)"),
        ("initial phase frames", "4", "GUI default"),
        ("avg interparticle spacing", f"{spacing_mm / vox:.4g} vox",
         f"(volume / N)^(1/3) = {spacing_mm:.3g} mm"),
        ("shake width", f"{0.25 * mm_per_px / vox:.4g} vox",
         f"0.25 px in object space (OpenLPT's 0.25 vox with its 1 vox ~ 1 px; "
         f"here 1 px ~ {mm_per_px:.3g} mm)"),
        ("predict field grid", "51,51,51", "GUI default"),
        ("predict field search radius", f"{max(25.0, 2 * speed / vox):.4g} vox",
         "GUI default 25 vox, at least 2 x the largest displacement"),
        ("IPR loops", "4", "GUI default"),
        ("shake loops", "4", "GUI default"),
        ("ghost threshold", "0.1", "OpenLPT 2.x configs' value (spec 2.7)"),
        ("2D tolerance", "1.0 px", "cameras exact (the check above); OpenLPT 2.x configs 0.8-1.0 px"),
        ("3D tolerance", f"{mm_per_px / vox:.4g} vox", "1 px in object space (spec 2.7: ~1 px equiv.)"),
        ("reduced cameras", "1", "GUI default (one camera dropped)"),
        ("reduced-camera IPR loops", "2", "GUI default"),
        ("2D threshold", str(thr),
         "median of the first image as fed to OpenLPT + 5 x the noise sigma (1.4826 MAD of "
         "frame 2 - frame 1, / sqrt 2), largest over cameras: " + ", ".join(f"{m:.1f}+5x{s:.2f}" for m, s in noise)),
        ("particle radius", f"{radius} px", f"2 x the largest spot sigma ({sig_hi} px)"),
        ("world unit", f"{a.unit_mm:g} mm", "OpenLPT's coordinates are world mm / this; 1 = as a user "
         "would (mm); >1 only to show what MAX_ERR_LINEARFIT costs"),
        ("preprocessing", a.preprocess, "OpenLPT's mean-background subtraction" if a.preprocess == "mean"
         else "images as recorded (flat background)"),
    ]
    with open(os.path.join(work, "choices.txt"), "w") as f:
        for k, v, why in choice:
            line = f"{k}: {v}  ({why})"
            print(line)
            f.write(line + "\n")
    out = os.path.join(work, "Results")
    os.makedirs(out, exist_ok=True)
    cfg = os.path.join(work, "config.txt")
    with open(cfg, "w") as f:
        f.write(f"# Frame Range: [startID,endID]\n0,{len(frames) - 1}\n")
        f.write("# Frame Rate: [Hz]\n1\n")
        f.write(f"# Number of Threads: (0: use as many as possible)\n{a.threads}\n")
        f.write(f"# Number of Cameras: \n{n}\n")
        f.write("# Camera File Path, Max Intensity\n")
        for i in range(n):
            f.write(f"{camdir}/cam{i}.txt,255\n")
        f.write("# Image File Path\n")
        for lp in lists:
            f.write(f"{lp}\n")
        f.write("# View Volume: (xmin,xmax,ymin,ymax,zmin,zmax)\n")
        f.write(",".join(f"{x / a.unit_mm:.6g}" for x in (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])) + "\n")
        f.write(f"# Voxel to MM: e.g. use 1000^3 voxel, (xmax-xmin)/1000\n{vox / a.unit_mm:.6g}\n")
        f.write(f"# Output Folder Path: \n{out}/\n")
        f.write("# Object Types: \nTracer\n")
        f.write(f"# STB Config Files:\n{work}/tracerConfig.txt\n")
        f.write("# Flag to load previous track files, previous frameID\n0,0\n")
        f.write(f"# Path to active long track files\n{out}/ConvergeTrack/\n")
        f.write(f"# Path to active short track files\n{out}/ConvergeTrack/\n")
    with open(os.path.join(work, "tracerConfig.txt"), "w") as f:
        f.write("############################\n######### Tracking #########\n############################\n")
        f.write("######### Initial Phase ############## \n")
        f.write(f"{1.5 * speed / vox:.4g} # Search radius for connecting tracks to objects\n")
        f.write("4 # Number of frames for initial phase\n")
        f.write("######### Convergence Phase ############# \n")
        f.write(f"{spacing_mm / vox:.4g} # Avg Interparticle spacing. (vox) to identify neighbour tracks \n\n")
        f.write("#########################\n######### Shake #########\n#########################\n")
        f.write(f"{0.25 * mm_per_px / vox:.4g} # shake width\n\n")
        f.write("#################################\n######### Predict Field #########\n"
                "#################################\n")
        f.write("51 # xgrid \n51 # ygrid\n51 # zgrid\n")
        f.write(f"{max(25.0, 2 * speed / vox):.4g} # searchRadius [voxel]\n\n")
        f.write("#######################\n######### IPR #########\n#######################\n")
        f.write("4   # No. of IPR loop\n4   # No. of Shake loop\n0.1 # ghost threshold\n")
        f.write("1.0   # 2D tolerance [px]\n")
        f.write(f"{mm_per_px / vox:.4g}  # 3D tolerance [voxel]\n\n")
        f.write("1 # number of reduced camera\n2 # no. of ipr loops for each reduced camera combination\n\n\n")
        f.write("###############################\n######### Object Info #########\n"
                "###############################\n")
        f.write(f"{thr} # 2D particle finder threshold\n")
        f.write(f"{radius} # Particle radius [px], for calculating residue image and shaking\n")

    off = detector_offset(pyopenlpt, work, exp, first, cfg)
    print(f"OpenLPT's 2D finder on frame {first}: median (finder - truth pixel) = "
          f"{off[0]:+.3f}, {off[1]:+.3f} px per camera 1 (camera files use {PIXEL_SHIFT:+g})")
    if not synth.get("realistic"):
        # round spots on a flat background: the finder's convention shows undisturbed
        assert max(abs(off[0] - PIXEL_SHIFT), abs(off[1] - PIXEL_SHIFT)) < 0.1, off

    # 4. run
    load0 = open("/proc/loadavg").read().split()[:3]
    t0 = time.time()
    c0 = os.times()
    sys.stdout.flush()
    saved = os.dup(1)
    logf = os.open(os.path.join(work, "openlpt.log"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(logf, 1)
    try:
        pyopenlpt.run(cfg)
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(logf)
    wall = time.time() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    load1 = open("/proc/loadavg").read().split()[:3]
    print(f"OpenLPT run: {wall:.1f} s wall, {cpu:.1f} s cpu, {len(frames)} frames: "
          f"{wall / len(frames):.3f} s/frame wall; load {' '.join(load0)} -> {' '.join(load1)}")

    log = open(os.path.join(work, "openlpt.log"), errors="replace").read()
    cut = sum(int(x) for x in re.findall(r"No\. of fail linear fit: (\d+)", log))
    print(f"OpenLPT log: {cut} long tracks cut by its linear-fit test (MAX_ERR_LINEARFIT = "
          f"{pyopenlpt.MAX_ERR_LINEARFIT} world units = {pyopenlpt.MAX_ERR_LINEARFIT * a.unit_mm:g} mm)")

    # 5. tracks -> rt_is / ptv_is
    res = os.path.join(work, "res")
    os.makedirs(res, exist_ok=True)
    tracks = convert(out, frames, res, a.unit_mm)
    timing = dict(wall_s=wall, cpu_s=cpu, frames=len(frames), wall_s_per_frame=wall / len(frames),
                  cpu_s_per_frame=cpu / len(frames), load_before=load0, load_after=load1,
                  threads=a.threads, tracks=tracks, linear_fit_cuts=cut, unit_mm=a.unit_mm, camera_check_px=worst)
    json.dump(timing, open(os.path.join(work, "timing.json"), "w"), indent=1)
    if a.openptv:
        subprocess.run([a.openptv, "score", exp, "--results", res, "--first", str(first), "--last",
                        str(last), "--json", os.path.join(work, "score.json")], check=True)


def detector_offset(pyopenlpt, work, exp, first, cfg):
    """Median offset of OpenLPT's 2D finder's centres from truth's pixel positions, camera 1."""
    s = pyopenlpt.BasicSetting()
    s.readConfig(cfg)
    tc = pyopenlpt.TracerConfig()
    tc.readConfig(os.path.join(work, "tracerConfig.txt"), s)
    img_list = [l.strip() for l in open(cfg).read().split("# Image File Path\n")[1].splitlines()][0]
    io = pyopenlpt.ImageIO("", img_list)
    objs = pyopenlpt.ObjectFinder2D().findObject2D(io.loadImg(0), tc)
    pts = np.array([[o._pt_center[0], o._pt_center[1]] for o in objs])
    t = read_truth(os.path.join(exp, "truth", f"truth.{first}"))[:, 4:6]
    d = []
    for q in pts:
        k = int(np.argmin(((t - q) ** 2).sum(1)))
        if np.linalg.norm(t[k] - q) < 0.8:
            d.append(q - t[k])
    return np.median(np.array(d), axis=0)


def convert(out, frames, res, unit=1.0):
    """OpenLPT's track CSVs (`TrackID,FrameID,WorldX,WorldY,WorldZ,...`, FrameID the 0-based
    image-list row) -> rt_is / ptv_is per frame; returns the number of tracks."""
    import csv as csvmod

    # STB's result: its long tracks (active, inactive, exited) at the last frame; short
    # tracks (< 4 frames, not yet confirmed) and the initial phase's files are left out.
    conv = os.path.join(out, "ConvergeTrack")
    files = sorted(glob.glob(os.path.join(conv, "LongTrack*.csv")) + glob.glob(os.path.join(conv, "ExitTrack*.csv")))
    if not files:
        sys.exit(f"no OpenLPT track files under {out}: {os.listdir(out)}")
    # rows: track id, frame id (0-based image-list row), x, y, z
    tracks = {}
    seen = set()
    for fp in files:
        with open(fp) as f:
            rd = csvmod.reader(f)
            head = next(rd)
            h = [x.strip().lower() for x in head]
            it = h.index("trackid")
            ifr = h.index("frameid")
            ix, iy, iz = h.index("worldx"), h.index("worldy"), h.index("worldz")
            for row in rd:
                if not row:
                    continue
                key = (os.path.basename(fp), row[it])
                fr = int(float(row[ifr]))
                if (key, fr) in seen:
                    continue
                seen.add((key, fr))
                tracks.setdefault(key, []).append((fr, *(unit * float(row[j]) for j in (ix, iy, iz))))
    per = {i: [] for i in range(len(frames))}
    for key, pts in tracks.items():
        pts.sort()
        for j, (fr, x, y, z) in enumerate(pts):
            if fr in per:
                per[fr].append([key, j, x, y, z])
    index = {}
    for fr, rows in per.items():
        for k, r in enumerate(rows):
            index[(fr, r[0], r[1])] = k
    for fr, rows in per.items():
        with open(os.path.join(res, f"rt_is.{frames[fr]}"), "w") as f:
            f.write(f"{len(rows)}\n")
            for k, r in enumerate(rows):
                f.write("%4d %9.3f %9.3f %9.3f %4d %4d %4d %4d\n" % (k + 1, r[2], r[3], r[4], -1, -1, -1, -1))
        with open(os.path.join(res, f"ptv_is.{frames[fr]}"), "w") as f:
            f.write(f"{len(rows)}\n")
            for k, r in enumerate(rows):
                key, j = r[0], r[1]
                pts = tracks[key]
                prev = next_ = None
                if j > 0 and pts[j - 1][0] == fr - 1:
                    prev = index.get((fr - 1, key, j - 1))
                if j + 1 < len(pts) and pts[j + 1][0] == fr + 1:
                    next_ = index.get((fr + 1, key, j + 1))
                f.write("%4d %4d %10.3f %10.3f %10.3f\n" % (
                    -1 if prev is None else prev, -2 if next_ is None else next_, r[2], r[3], r[4]))
    return len(tracks)


if __name__ == "__main__":
    main()
