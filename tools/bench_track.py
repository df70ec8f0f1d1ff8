#!/usr/bin/env python3
"""Tracking benchmark: forward + backward tracking on test_cavity, liboptv 0.3.2 (optv's
Tracker) next to openptv-rs (`openptv track`, release build), in one run.

usage:
  cargo build --release -p openptv-cli
  /work/venv-optv/bin/python tools/bench_track.py [--reps N] [--first F --last L]

Inputs (both sides, fresh copies in a temp folder for every repetition): data/test_cavity's
parameters/ and cal/, the sequence-step outputs reference_liboptv/sequence/rt_is.* as res/,
reference_liboptv/detect/*_targets as img/. liboptv: `Tracker(...).full_forward()` then a
new `Tracker(...).full_backward()`, timed inside Python (imports and parameter reading
excluded: favourable to liboptv). openptv-rs, two modes: two whole processes `openptv track`
and `openptv track --backward`, and one process `openptv track --both` (start-up, parameter
reading, file I/O included). The order of the three rotates with the repetition. Prints the
medians of wall time and of CPU time (user + system, all threads) and the ratios of both
modes; on a loaded machine the CPU-time ratio is the steadier one. Checks that every
result file (rt_is, ptv_is, added and the rewritten _targets) is identical in all three.
`--openptv BIN` times another binary; one without `--both` (main before it) is timed in
the two-process mode only.

Where the interpreter also has openptv's Python package (`import openptv`, e.g. the venv of
tools/test_python.sh: `target/venv-py/bin/python tools/bench_track.py`), a fourth mode runs
the same in-process script as liboptv's with openptv's optv-compatible `Tracker` (same
timing: parameter reading excluded): the comparison a PyPTV user sees.
"""
import argparse, importlib, importlib.util, os, resource, shutil, statistics, subprocess, tempfile, time
from pathlib import Path

root = Path(__file__).resolve().parent.parent
ap = argparse.ArgumentParser()
ap.add_argument("--reps", type=int, default=7)
ap.add_argument("--first", type=int, default=10000)
ap.add_argument("--last", type=int, default=10004)
ap.add_argument("--openptv", default=str(root / "target/release/openptv"))
a = ap.parse_args()
cav = root / "data/test_cavity"


def prepare(dst):
    shutil.copytree(cav / "parameters", dst / "parameters")
    shutil.copytree(cav / "cal", dst / "cal")
    shutil.copytree(cav / "reference_liboptv/sequence", dst / "res")
    shutil.copytree(cav / "reference_liboptv/detect", dst / "img")


def in_process(mod, work):
    """optv's (or openptv's) Tracker: full_forward, then a new Tracker's full_backward."""
    Calibration = importlib.import_module(mod + ".calibration").Calibration
    par = importlib.import_module(mod + ".parameters")
    ControlParams, VolumeParams = par.ControlParams, par.VolumeParams
    TrackingParams, SequenceParams = par.TrackingParams, par.SequenceParams
    trk = importlib.import_module(mod + ".tracker")
    Tracker, default_naming = trk.Tracker, trk.default_naming
    cwd = os.getcwd()
    os.chdir(work)
    n = int(open("parameters/ptv.par").readline())
    cpar = ControlParams(n); cpar.read_control_par("parameters/ptv.par")
    vpar = VolumeParams(); vpar.read_volume_par("parameters/criteria.par")
    tpar = TrackingParams(); tpar.read_track_par("parameters/track.par")
    spar = SequenceParams(num_cams=n); spar.read_sequence_par("parameters/sequence.par", n)
    for i in range(n):
        spar.set_img_base_name(i, spar.get_img_base_name(i).replace("%d", ""))
    spar.set_first(a.first); spar.set_last(a.last)
    cals = []
    for i in range(n):
        base = cpar.get_cal_img_base_name(i); c = Calibration()
        c.from_file((base + ".ori").encode(), (base + ".addpar").encode()); cals.append(c)
    devnull = os.open(os.devnull, os.O_WRONLY); saved = os.dup(1); os.dup2(devnull, 1)
    t0, c0 = time.perf_counter(), time.process_time()
    Tracker(cpar, vpar, tpar, spar, cals, default_naming).full_forward()
    Tracker(cpar, vpar, tpar, spar, cals, default_naming).full_backward()
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    os.dup2(saved, 1); os.close(devnull); os.close(saved)
    os.chdir(cwd)
    return dt, dc


def liboptv(work):
    return in_process("optv", work)


def ours_python(work):
    return in_process("openptv", work)


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


RNG = ["--first", str(a.first), "--last", str(a.last), "--quiet"]


def ours(work):
    t0, c0 = time.perf_counter(), child_cpu()
    subprocess.run([a.openptv, "track", str(work)] + RNG, check=True)
    subprocess.run([a.openptv, "track", str(work), "--backward"] + RNG, check=True)
    return time.perf_counter() - t0, child_cpu() - c0


def ours_both(work):
    t0, c0 = time.perf_counter(), child_cpu()
    subprocess.run([a.openptv, "track", str(work), "--both"] + RNG, check=True)
    return time.perf_counter() - t0, child_cpu() - c0


def outputs(work):
    files = [f"res/{k}.{f}" for f in range(a.first, a.last + 1) for k in ["rt_is", "ptv_is", "added"]]
    files += sorted(str(p.relative_to(work)) for p in (work / "img").glob("*_targets"))
    return {f: (work / f).read_bytes() for f in files}


has_both = b"--both" in subprocess.run([a.openptv, "track", "--help"], capture_output=True).stdout
modes = {"liboptv": liboptv, "two": ours}
if has_both:
    modes["one"] = ours_both
has_py = importlib.util.find_spec("openptv") is not None
if has_py:
    modes["py"] = ours_python
wall = {m: [] for m in modes}
cpu = {m: [] for m in modes}
same = True
for rep in range(a.reps):
    with tempfile.TemporaryDirectory() as tmp:
        order = list(modes)
        order = order[rep % len(order):] + order[:rep % len(order)]
        work = {}
        for m in order:
            work[m] = Path(tmp) / m
            prepare(work[m])
        for m in order:
            w, c = modes[m](work[m])
            wall[m].append(w); cpu[m].append(c)
        ref = outputs(work["liboptv"])
        for m in modes:
            if m != "liboptv":
                same &= outputs(work[m]) == ref
lib, lib_cpu = wall["liboptv"], cpu["liboptv"]

med = statistics.median
print(f"test_cavity frames {a.first}-{a.last}, forward + backward tracking, {a.reps} repetitions, "
      f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
print(f"liboptv (optv 0.3.2 Tracker, in-process) : {med(lib) * 1000:9.1f} ms (median; min {min(lib) * 1000:.1f})")


def report(mode, label, suffix, with_cpu):
    """One openptv-rs mode's lines: its wall time, the ratio, optionally the CPU ratio."""
    w, c = wall[mode], cpu[mode]
    print(f"{label:41s}: {med(w) * 1000:9.1f} ms (median; min {min(w) * 1000:.1f})")
    print(f"{'ratio liboptv / openptv-rs' + suffix:41s}: {med(lib) / med(w):9.1f}x (median)")
    if with_cpu:
        print(f"{'CPU time liboptv / openptv-rs' + suffix:38s}: {med(lib_cpu) * 1000:7.1f} / {med(c) * 1000:.1f} ms"
              f" = {med(lib_cpu) / med(c):.1f}x (medians; ours all threads)")


report("two", "openptv-rs (2 x `openptv track` process) ", "", True)
if has_both:
    report("one", "openptv-rs (1 x `openptv track --both`)  ", " --both", True)
if has_py:
    report("py", "openptv-rs Python Tracker (in-process)   ", " Python", False)
print(f"result files identical (rt_is, ptv_is, added, _targets): {same}")
