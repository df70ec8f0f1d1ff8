#!/usr/bin/env python3
"""Detection-stage benchmark: read + highpass + detection (+ y-sort) of every camera image
of an experiment, liboptv 0.3.2 (optv on PyPI, the same calls as tools/liboptv_reference.py:
imageio imread, preprocess_image(img, 0, cpar, 25), target_recognition, sort_y) against
openptv-rs (crates/openptv/examples/bench_detect.rs: pipeline::detect::detect_frames, all
cameras and frames in parallel), in ONE run, alternating repetitions.

usage:
  cargo build --release -p openptv --example bench_detect
  /work/venv-optv/bin/python tools/bench_detect.py [EXP_DIR] [--first F --last L] [--reps N]

Reported: median wall seconds per repetition (all images) of each side and their ratio,
for openptv-rs both the first call in a fresh process ("cold": its thread pool started and
its buffers faulted in inside the timing) and a second call in the same process ("warm":
like liboptv's side, which is timed in a Python process that has already run it once),
the median CPU seconds (all threads; the fair figure on a machine shared with other work,
where wall times mostly measure the other load) and their ratio, the machine's core count
and load average; also openptv-rs single-threaded per-step times.
Both sides read the images from the page cache after the warm-up repetition.
"""
import argparse, json, os, statistics, subprocess, time
from pathlib import Path

root = Path(__file__).resolve().parent.parent
ap = argparse.ArgumentParser()
ap.add_argument("exp", nargs="?", default=str(root / "data/test_cavity"))
ap.add_argument("--first", type=int, default=10000)
ap.add_argument("--last", type=int, default=10004)
ap.add_argument("--reps", type=int, default=7)
ap.add_argument("--bin", default=str(root / "target/release/examples/bench_detect"))
a = ap.parse_args()

from imageio.v3 import imread
from optv.parameters import ControlParams, TargetParams, SequenceParams
from optv.image_processing import preprocess_image
from optv.segmentation import target_recognition

exp = Path(a.exp).resolve()
os.chdir(exp)
n_cams = int(open("parameters/ptv.par").readline())
cpar = ControlParams(n_cams); cpar.read_control_par("parameters/ptv.par")
tpar = TargetParams(n_cams); tpar.read("parameters/targ_rec.par")
spar = SequenceParams(num_cams=n_cams); spar.read_sequence_par("parameters/sequence.par", n_cams)

def image_name(base, frame):
    return base % frame if "%" in base else base + str(frame)

def liboptv_once():
    t0 = time.perf_counter(); c0 = time.process_time(); count = 0
    for frame in range(a.first, a.last + 1):
        for i in range(n_cams):
            img = imread(image_name(spar.get_img_base_name(i), frame))
            if img.ndim > 2: img = img[..., 0]
            hp = preprocess_image(img, 0, cpar, 25) if cpar.get_hp_flag() else img
            targs = target_recognition(hp, tpar, i, cpar); targs.sort_y()
            count += len(targs)
    return time.perf_counter() - t0, time.process_time() - c0, count

def ours_once():
    r = subprocess.run([a.bin, str(exp), str(a.first), str(a.last), "2"],
                       check=True, capture_output=True, text=True)
    return json.loads(r.stdout)

liboptv_once(); ours_once()  # warm-up (page cache, lazy imports)
lib, ours, single, lib_cpu, ours_cpu, warm, warm_cpu = [], [], [], [], [], [], []
for rep in range(a.reps):
    t, c, n_lib = liboptv_once(); lib.append(t); lib_cpu.append(c)
    o = ours_once(); ours.append(o["wall"][0]); ours_cpu.append(o["cpu"][0])
    warm.append(o["wall"][1]); warm_cpu.append(o["cpu"][1])
    single.append(o["single"])
    assert o["targets"] == n_lib, (o["targets"], n_lib)
ml, mo = statistics.median(lib), statistics.median(ours)
n_img = (a.last - a.first + 1) * n_cams
print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; "
      f"{n_img} images, {n_lib} targets, {a.reps} repetitions (medians)")
print(f"liboptv 0.3.2 : {ml * 1e3:8.1f} ms  ({ml / n_img * 1e3:.2f} ms/image, 1 thread)")
mw = statistics.median(warm)
print(f"openptv-rs    : {mo * 1e3:8.1f} ms  ({mo / n_img * 1e3:.2f} ms/image, "
      f"{o['threads']} threads; first call in a fresh process)")
print(f"openptv-rs    : {mw * 1e3:8.1f} ms  ({mw / n_img * 1e3:.2f} ms/image, "
      f"{o['threads']} threads; second call, warm like liboptv's side)")
print(f"ratio liboptv / openptv-rs (wall): {ml / mo:.2f}x cold, {ml / mw:.2f}x warm")
cl, co = statistics.median(lib_cpu), statistics.median(ours_cpu)
print(f"CPU time: liboptv {cl * 1e3:.1f} ms, openptv-rs {co * 1e3:.1f} ms (all threads); "
      f"ratio {cl / co:.2f}x per core; warm {statistics.median(warm_cpu) * 1e3:.1f} ms, "
      f"{cl / statistics.median(warm_cpu):.2f}x")
for k in ["read", "highpass", "targets"]:
    v = statistics.median(s[k] for s in single)
    print(f"  openptv-rs single-thread {k:9s} {v / n_img * 1e3:.2f} ms/image")
print("all wall times (s): liboptv", " ".join(f"{v:.3f}" for v in lib),
      "| openptv-rs", " ".join(f"{v:.3f}" for v in ours),
      "| openptv-rs warm", " ".join(f"{v:.3f}" for v in warm))
