#!/usr/bin/env python3
"""Whole-pipeline benchmark: openptv-rs `openptv run` next to liboptv 0.3.2 (optv on PyPI,
driven stage by stage by tools/liboptv_reference.py) on the same experiment, in one run.

usage:
  python3 -m venv .venv-optv && .venv-optv/bin/pip install optv==0.3.2 imageio
  cargo build --release -p openptv-cli
  .venv-optv/bin/python tools/bench_pipeline.py [EXP_DIR] [--first F --last L] [--reps N]

Both sides do detection (with highpass), correspondences, 3D positions, forward and
backward tracking, and write their result files. Reported: the median wall time of N
repetitions of each whole process (including start-up and file I/O), liboptv's own
per-stage sum (from its timings.json, i.e. excluding Python start-up), and the ratios.
"""
import argparse, json, os, shutil, statistics, subprocess, sys, tempfile, time
from pathlib import Path

root = Path(__file__).resolve().parent.parent
ap = argparse.ArgumentParser()
ap.add_argument("exp", nargs="?", default=str(root / "data/test_cavity"))
ap.add_argument("--first", type=int, default=10000)
ap.add_argument("--last", type=int, default=10004)
ap.add_argument("--reps", type=int, default=5)
ap.add_argument("--openptv", default=str(root / "target/release/openptv"))
a = ap.parse_args()

rng = ["--first", str(a.first), "--last", str(a.last)]
lib_wall, lib_stage, ours_wall = [], [], []
for rep in range(a.reps):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ref"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(root / "tools/liboptv_reference.py"), a.exp, str(out)] + rng,
                       check=True, stdout=subprocess.DEVNULL)
        lib_wall.append(time.perf_counter() - t0)
        lib_stage.append(sum(json.load(open(out / "timings.json"))["seconds"].values()))
        ours = Path(tmp) / "ours"
        t0 = time.perf_counter()
        subprocess.run([a.openptv, "run", a.exp, "--out", str(ours), "--quiet"] + rng,
                       check=True, stdout=subprocess.DEVNULL)
        ours_wall.append(time.perf_counter() - t0)

med = statistics.median
print(f"experiment {a.exp}, frames {a.first}-{a.last}, {a.reps} repetitions, {os.cpu_count()} cores")
print(f"liboptv (optv 0.3.2) whole process : {med(lib_wall):8.3f} s (median)")
print(f"liboptv sum of its stage timers    : {med(lib_stage):8.3f} s (median)")
print(f"openptv-rs `openptv run`           : {med(ours_wall):8.3f} s (median)")
print(f"ratio (whole process)              : {med(lib_wall) / med(ours_wall):8.1f}x")
print(f"ratio (liboptv stage timers only)  : {med(lib_stage) / med(ours_wall):8.1f}x")
