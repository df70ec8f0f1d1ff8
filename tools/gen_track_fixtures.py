#!/usr/bin/env python3
"""Tracking fixtures from liboptv (optv 0.3.2's Tracker) for the Rust tests.

usage: /work/venv-optv/bin/python tools/gen_track_fixtures.py [PY_TESTS_TRACK_DIR]

Input: liboptv's py_bind/test/testing_fodder/track (3 symmetric cameras, 1920x1080, one
particle on a straight line, frames 10001-10005, frame 10003 empty; the setup of
py_bind/test/test_tracker.py, conf.yaml). It is laid out as an experiment folder under
crates/openptv/tests/fixtures/track/newpart/input/ (parameters/*.par, cal/, img/*_targets,
res/rt_is.*), then optv runs on a scratch copy of that folder:
  Tracker(cpar, vpar, tpar, spar, cals, default_naming).full_forward()  -> expected/forward/
  Tracker(...).full_backward()                                           -> expected/backward/
Each snapshot holds rt_is, ptv_is, added and the _targets files as the tracker left them.
add = 1 as in conf.yaml.
"""
import os, shutil, sys, tempfile
from pathlib import Path
from optv.calibration import Calibration
from optv.parameters import ControlParams, VolumeParams, TrackingParams, SequenceParams
from optv.tracker import Tracker, default_naming

root = Path(__file__).resolve().parent.parent
src = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/datasets/liboptv_fodder/py_tests/track")
fx = root / "crates/openptv/tests/fixtures/track/newpart"
inp = fx / "input"
if inp.exists():
    shutil.rmtree(inp)
for d in ["parameters", "cal", "img", "res"]:
    (inp / d).mkdir(parents=True)
N = 3
# conf.yaml of test_tracker.py, as liboptv .par files.
(inp / "parameters/ptv.par").write_text(
    f"{N}\n" + "".join(f"img/cam{c}.\ncal/sym_cam{c}.tif\n" for c in range(1, N + 1))
    + "1\n0\n1\n1920\n1080\n0.00556\n0.00556\n0\n1\n1\n1\n0\n")
(inp / "parameters/criteria.par").write_text(
    "-30\n-20\n20\n30\n-20\n20\n0.02\n0.02\n0.02\n0.02\n33\n0.15\n")
(inp / "parameters/sequence.par").write_text(
    "".join(f"img/cam{c}.\n" for c in range(1, N + 1)) + "10001\n10005\n")
(inp / "parameters/targ_rec.par").write_text("9\n9\n9\n11\n100\n4\n500\n2\n100\n2\n100\n150\n2\n")
for c in range(1, N + 1):
    shutil.copy(src / f"cal/sym_cam{c}.tif.ori", inp / f"cal/sym_cam{c}.tif.ori")
    shutil.copy(src / "cal/cam1.tif.addpar", inp / f"cal/sym_cam{c}.tif.addpar")
    for f in range(10001, 10006):
        shutil.copy(src / f"newpart/cam{c}.{f}_targets", inp / f"img/cam{c}.{f}_targets")
for f in range(10001, 10006):
    shutil.copy(src / f"res_orig/particles.{f}", inp / f"res/rt_is.{f}")


def run(out):
    work = Path(tempfile.mkdtemp()) / "exp"
    shutil.copytree(inp, work)
    cwd = os.getcwd()
    os.chdir(work)
    (inp / "parameters/track.par").write_text("-1.5\n1.5\n-1.5\n1.5\n-1.5\n1.5\n110\n0.5\n1\n")
    shutil.copy(inp / "parameters/track.par", "parameters/track.par")
    cpar = ControlParams(N); cpar.read_control_par("parameters/ptv.par")
    vpar = VolumeParams(); vpar.read_volume_par("parameters/criteria.par")
    tpar = TrackingParams(); tpar.read_track_par("parameters/track.par")
    spar = SequenceParams(num_cams=N); spar.read_sequence_par("parameters/sequence.par", N)
    cals = []
    for c in range(N):
        cal = Calibration()
        cal.from_file(f"cal/sym_cam{c + 1}.tif.ori".encode(), f"cal/sym_cam{c + 1}.tif.addpar".encode())
        cals.append(cal)
    for stage, meth in [("forward", "full_forward"), ("backward", "full_backward")]:
        getattr(Tracker(cpar, vpar, tpar, spar, cals, default_naming), meth)()
        d = out / stage
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        for p in sorted(list(Path("res").glob("*")) + list(Path("img").glob("*_targets"))):
            shutil.copy(p, d / p.name)
    os.chdir(cwd)
    shutil.rmtree(work.parent)


run(fx / "expected")
print("fixtures written to", fx)


# --- Scenario 2: test_cavity with an empty frame (liboptv's "unreadable frame" quirk) -----
# Inputs: data/test_cavity (parameters, cal) + reference_liboptv/sequence rt_is and detect
# targets, frames 10000-10004, with rt_is.10004 replaced by "0\n". liboptv then keeps the
# stale targets (and particles) of the ring slot for 10004 (frame 10000), writes them as 10004's _targets, and writes -1
# headers; track.par's add is switched off (see below). The outputs are large, so the fixture lists for every file its size and FNV-1a
# 64-bit digest (crates/openptv/tests/track_quirks.rs recomputes both).
def fnv1a64(data):
    h = 0xcbf29ce484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


cav = root / "data/test_cavity"
work = Path(tempfile.mkdtemp()) / "exp"
shutil.copytree(cav / "parameters", work / "parameters")
shutil.copytree(cav / "cal", work / "cal")
(work / "res").mkdir()
(work / "img").mkdir()
for f in range(10000, 10005):
    shutil.copy(cav / f"reference_liboptv/sequence/rt_is.{f}", work / f"res/rt_is.{f}")
    for c in range(1, 5):
        shutil.copy(cav / f"reference_liboptv/detect/cam{c}.{f}_targets", work / f"img/cam{c}.{f}_targets")
(work / "res/rt_is.10004").write_text("0\n")
os.chdir(work)
cpar = ControlParams(4); cpar.read_control_par("parameters/ptv.par")
vpar = VolumeParams(); vpar.read_volume_par("parameters/criteria.par")
tpar = TrackingParams(); tpar.read_track_par("parameters/track.par")
# add = 0: with add = 1 liboptv appends particles to the unreadable frame at row -1
# (heap corruption, it aborts in free()); that case has no reference.
tpar.set_add(0)
spar = SequenceParams(num_cams=4); spar.read_sequence_par("parameters/sequence.par", 4)
for c in range(4):
    spar.set_img_base_name(c, f"img/cam{c + 1}.")
spar.set_first(10000); spar.set_last(10004)
cals = []
for c in range(4):
    cal = Calibration()
    cal.from_file(f"cal/cam{c + 1}.tif.ori".encode(), f"cal/cam{c + 1}.tif.addpar".encode())
    cals.append(cal)
lines = []
for stage, meth in [("forward", "full_forward"), ("backward", "full_backward")]:
    getattr(Tracker(cpar, vpar, tpar, spar, cals, default_naming), meth)()
    for p in sorted(list(Path("res").glob("*")) + list(Path("img").glob("*_targets"))):
        data = p.read_bytes()
        lines.append(f"{stage} {p.name} {len(data)} {fnv1a64(data):016x}\n")
os.chdir(root)
shutil.rmtree(work.parent)
(root / "crates/openptv/tests/fixtures/track/cavity_empty_10004.txt").write_text(
    "# stage file bytes fnv1a64 -- tools/gen_track_fixtures.py, optv 0.3.2\n" + "".join(lines))
