#!/usr/bin/env python3
"""Correspondences + 3D positions: openptv-rs next to liboptv 0.3.2 (optv on PyPI), in one run.

usage (repository root):
  cargo build --release -p openptv --example corresp_bench
  /work/venv-optv/bin/python tools/bench_corresp.py [--rounds 7] [--reps 3]
      [--sizes 1000 5000 20000] [--exe OTHER_BUILD/examples/corresp_bench]
      [--baseline OTHER_BUILD/examples/corresp_bench]

1. Synthetic scenes: N random 3D points in test_cavity's observation volume
   (x -40..40, y -30..50, z -20..25 mm) projected with optv into its 4 cameras, kept when
   inside all 4 sensors, N targets per camera (same blob statistics in every camera, order
   shuffled, then y-sorted as PyPTV does), written as _targets files; epipolar band eps0 =
   0.01 mm (1 px = 0.012 mm; the shipped 0.2 mm band would give ~150 candidates per search at
   20k targets and a combinatorial quadruplet search in both implementations).
2. test_cavity frames 10000-10004 with its own parameters, from
   data/test_cavity/reference_liboptv/detect/*_targets.
Both sides time flat coordinates (MatchedCoords) + correspondences + point positions, from
targets in memory; liboptv runs the frames one after the other (Python loop), openptv-rs with
its own parallelism (rayon: frames, camera pairs, target chunks).
Interleaved rounds (the VM's speed drifts by tens of % within minutes, so both sides are
timed in the same seconds): each of --rounds rounds (--synth-rounds for the synthetic rows)
times one liboptv run and one openptv-rs process (the median of its --reps runs, warm), in
alternating order; with --baseline, a second openptv-rs build in the same rounds (same-minute
A/B). Printed per case: the medians over the rounds, the ratio of the medians and the range
of the per-round ratios. Checked: both give the same clique counts and the same rt_is files.
CPU time (user + sys): liboptv's per run, openptv-rs's per run from the child's rusage,
(CPU of a REPS-run process - CPU of a 1-run process) / (REPS - 1) (needs --reps >= 2);
medians over the rounds.
"""
import argparse, json, os, resource, shutil, statistics, subprocess, tempfile, time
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
cav = root / "data/test_cavity"
exe = root / "target/release/examples/corresp_bench"
ap = argparse.ArgumentParser()
ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (test_cavity)")
ap.add_argument("--synth-rounds", type=int, default=3, help="interleaved rounds (synthetic rows)")
ap.add_argument("--reps", type=int, default=3, help="runs inside each openptv-rs process")
ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
ap.add_argument("--eps0", type=float, default=0.01)
ap.add_argument("--keep", help="keep the generated files in this folder")
ap.add_argument("--exe", help="openptv-rs driver to time (default: this checkout's corresp_bench)")
ap.add_argument("--baseline", help="a second openptv-rs driver timed in the same rounds")
a = ap.parse_args()
if a.exe:
    exe = Path(a.exe).resolve()
base_exe = Path(a.baseline).resolve() if a.baseline else None

os.chdir(cav)
cpar = ControlParams(4); cpar.read_control_par("parameters/ptv.par")
vpar = VolumeParams(); vpar.read_volume_par("parameters/criteria.par")
cals = []
for i in range(4):
    c = Calibration(); c.from_file(f"cal/cam{i + 1}.tif.ori".encode(), f"cal/cam{i + 1}.tif.addpar".encode())
    cals.append(c)
imx, imy = 1280, 1024


def optv_frames(frames_targets, vp, out=None):
    """liboptv: MatchedCoords + correspondences + point_positions per frame; rt_is rows."""
    res = []
    for fr, targs in frames_targets:
        mcs = [MatchedCoords(t, cpar, c) for t, c in zip(targs, cals)]
        _, corresp, _ = correspondences(targs, mcs, cals, vp, cpar)
        sc = np.concatenate(corresp, axis=1)
        flat = np.array([m.get_by_pnrs(cc) for m, cc in zip(mcs, sc)])
        pos, _ = point_positions(flat.transpose(1, 0, 2), cpar, cals, vp)
        res.append((fr, [c.shape[1] for c in corresp], pos, sc))
    return res


def write_rt_is(path, pos, sc):
    with open(path, "w") as f:
        f.write(f"{pos.shape[0]}\n")
        for k, pt in enumerate(pos):
            f.write("%4d %9.3f %9.3f %9.3f %4d %4d %4d %4d\n" % ((k + 1,) + tuple(pt) + tuple(sc[:, k])))


def time_optv(frames_targets, vp):
    """One liboptv run: (wall s, CPU s, rt_is rows)."""
    for _, targs in frames_targets:  # correspondences writes tnr: reset
        for t in targs:
            for x in t:
                x.set_tnr(-1)
    c0 = time.process_time(); t0 = time.perf_counter(); r = optv_frames(frames_targets, vp)
    return time.perf_counter() - t0, time.process_time() - c0, r


def child_cpu(args):
    """Runs args; returns (stdout, user + sys CPU seconds of the child)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(args, capture_output=True, text=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed: {p.stderr}")
    return p.stdout, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def time_ours(drv, tdir, first, last, eps0, outdir):
    """One openptv-rs process of --reps runs: its JSON (median_s = median of the runs) and
    cpu_s, the CPU per run (see the docstring)."""
    args = [str(drv), str(cav), str(tdir), str(first), str(last), str(a.reps)]
    args += [repr(eps0 if eps0 is not None else vpar.get_eps0()), str(outdir)]
    out, cpu = child_cpu(args)
    one = args[:5] + ["1"] + args[6:]
    _, cpu1 = child_cpu(one)
    res = json.loads(out)
    res["cpu_s"] = (cpu - cpu1) / max(a.reps - 1, 1)
    return res


def rounds(n, frames_targets, vp, tdir, first, last, eps0, outdir):
    """n interleaved rounds; per side the lists of wall and CPU times, liboptv's rows and our
    last JSON (per driver)."""
    drivers = [("ours", exe)] + ([("baseline", base_exe)] if base_exe else [])
    wall = {k: [] for k in ["liboptv"] + [d for d, _ in drivers]}
    cpu = {k: [] for k in wall}
    last_json, r = {}, None
    for i in range(n):
        order = [("liboptv", None)] + drivers
        shift = i % len(order)
        for name, drv in order[shift:] + order[:shift]:
            if drv is None:
                t, c, r = time_optv(frames_targets, vp)
            else:
                o = outdir / name; o.mkdir(exist_ok=True)
                res = time_ours(drv, tdir, first, last, eps0, o)
                t, c, last_json[name] = res["median_s"], res["cpu_s"], res
            wall[name].append(t); cpu[name].append(c)
    return wall, cpu, r, last_json


def synth(n, seed, tdir, frame):
    rng = np.random.default_rng(seed)
    pts = np.empty((0, 3))
    while len(pts) < n:
        p = np.column_stack([rng.uniform(-40, 40, 4 * n), rng.uniform(-30, 50, 4 * n), rng.uniform(-20, 25, 4 * n)])
        ok = np.ones(len(p), bool); pix = []
        for c in cals:
            px = convert_arr_metric_to_pixel(image_coordinates(p, c, cpar.get_multimedia_params()), cpar)
            pix.append(px); ok &= (px[:, 0] > 0) & (px[:, 0] < imx) & (px[:, 1] > 0) & (px[:, 1] < imy)
        pts = np.vstack([pts, p[ok]])
    pts = pts[:n]
    size = rng.integers(6, 30, n); sumg = rng.integers(300, 3000, n)
    for k, c in enumerate(cals):
        px = convert_arr_metric_to_pixel(image_coordinates(pts, c, cpar.get_multimedia_params()), cpar)
        order = rng.permutation(n)
        targs = TargetArray(n)
        for j, i in enumerate(order):
            t = targs[j]; t.set_pos(px[i]); t.set_pnr(j); t.set_tnr(-1)
            t.set_pixel_counts(int(size[i]), 4, 4); t.set_sum_grey_value(int(sumg[i]))
        targs.sort_y()
        targs.write(str(tdir / f"cam{k + 1}.").encode(), frame)


med = statistics.median
tmp = Path(a.keep) if a.keep else Path(tempfile.mkdtemp())
tmp.mkdir(parents=True, exist_ok=True)
rows = []


def add_rows(name, wall, cpu, r, js, frames, outdir):
    for drv in [k for k in wall if k != "liboptv"]:
        same = all((outdir / drv / f"rt_is.{f}").read_text() == (outdir / f"optv.{f}").read_text() for f in frames)
        ratios = [l / o for l, o in zip(wall["liboptv"], wall[drv])]
        label = name if drv == "ours" else f"{name} (baseline)"
        rows.append((label, med(wall["liboptv"]), med(wall[drv]), min(ratios), max(ratios), med(cpu["liboptv"]),
                     med(cpu[drv]), r[0][1], js[drv]["counts"][0], sum(js[drv]["truncated_searches"]), same))


vp_s = VolumeParams(); vp_s.read_volume_par("parameters/criteria.par"); vp_s.set_eps0(a.eps0)
for n in a.sizes:
    d = tmp / f"n{n}"; d.mkdir(exist_ok=True); o = tmp / f"out{n}"; o.mkdir(exist_ok=True)
    synth(n, n, d, 10001)
    ft = [(10001, [read_targets(str(d / f"cam{k + 1}."), 10001) for k in range(4)])]
    wall, cpu, r, js = rounds(a.synth_rounds, ft, vp_s, d, 10001, 10001, a.eps0, o)
    write_rt_is(o / "optv.10001", r[0][2], r[0][3])
    add_rows(f"synthetic {n}/cam", wall, cpu, r, js, [10001], o)

frames = list(range(10000, 10005))
d = tmp / "cavity"; d.mkdir(exist_ok=True); o = tmp / "outcav"; o.mkdir(exist_ok=True)
for f in frames:
    for k in range(4):
        shutil.copy(cav / f"reference_liboptv/detect/cam{k + 1}.{f}_targets", d / f"cam{k + 1}.{f}_targets")
ft = [(f, [read_targets(str(d / f"cam{k + 1}."), f) for k in range(4)]) for f in frames]
wall, cpu, r, js = rounds(a.rounds, ft, vpar, d, frames[0], frames[-1], None, o)
for fr, _, pos, sc in r:
    write_rt_is(o / f"optv.{fr}", pos, sc)
add_rows("test_cavity 5 frames", wall, cpu, r, js, frames, o)

print(f"machine: {os.cpu_count()} cores, openptv-rs threads {js['ours']['threads']}; interleaved rounds: "
      f"{a.rounds} (test_cavity), {a.synth_rounds} (synthetic); openptv-rs: median of {a.reps} runs per process; "
      f"synthetic eps0 = {a.eps0} mm")
print(f"load average {open('/proc/loadavg').read().split()[:3]}")
print(f"{'case':35s} {'liboptv s':>10s} {'openptv-rs s':>12s} {'ratio':>7s} {'rounds':>11s} {'CPU lib s':>10s} {'CPU ours s':>10s} {'ratio':>6s}  cliques (liboptv | ours)   trunc  same rt_is")
for name, tl, to, rlo, rhi, cpl, cpo, cl, co, tr, same in rows:
    print(f"{name:35s} {tl:10.4f} {to:12.4f} {tl / to:7.1f} {rlo:5.1f}-{rhi:<5.1f} {cpl:10.4f} {cpo:10.4f} "
          f"{cpl / cpo if cpo > 0 else float('nan'):6.1f}  {str(cl):18s} {str(co):18s} {tr:5d}  {same}")
if not a.keep:
    shutil.rmtree(tmp)
