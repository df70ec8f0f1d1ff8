"""openptv.tracker against optv.tracker on test_cavity frames 10000-10004: the same input
files (liboptv's sequence results and targets, data/test_cavity/reference_liboptv) tracked
forward and backward by both; every written file must be byte-identical."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

import openptv.parameters as opar
import openptv.tracker as otrk
import optv.parameters as rpar
import optv.tracker as rtrk
from conftest import CAVITY
from helpers import cavity_cals, cavity_control, cavity_volume

REF = CAVITY / "reference_liboptv"
FRAMES = range(10000, 10005)


def prepare(root: Path) -> None:
    (root / "img").mkdir(parents=True)
    (root / "res").mkdir()
    for f in FRAMES:
        for cam in range(1, 5):
            shutil.copy(REF / "detect" / f"cam{cam}.{f}_targets", root / "img")
        shutil.copy(REF / "sequence" / f"rt_is.{f}", root / "res")


def params(lib):
    tpar = lib.TrackingParams()
    tpar.read_track_par(str(CAVITY / "parameters" / "track.par"))
    spar = lib.SequenceParams(image_base=[f"img/cam{c}." for c in range(1, 5)],
                              frame_range=(FRAMES[0], FRAMES[-1]))  # fmt: skip
    return tpar, spar


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def run(root: Path, lib, trk, cpar, vpar, cals, backward: bool, stepwise: bool = False):
    old = os.getcwd()
    os.chdir(root)
    try:
        tpar, spar = params(lib)
        t = trk.Tracker(cpar, vpar, tpar, spar, cals)
        if stepwise:
            t.restart()
            while t.step_forward():
                pass
            t.finalize()
        else:
            t.full_forward()
        if backward:
            t.full_backward()
    finally:
        os.chdir(old)


@pytest.mark.parametrize("backward", [False, True])
def test_tracking_writes_the_same_files_as_optv(tmp_path, backward):
    oc, rc = cavity_control()
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    prepare(tmp_path / "o")
    prepare(tmp_path / "r")
    run(tmp_path / "o", opar, otrk, oc, ov, ocs, backward)
    run(tmp_path / "r", rpar, rtrk, rc, rv, rcs, backward)
    o, r = tree(tmp_path / "o"), tree(tmp_path / "r")
    assert sorted(o) == sorted(r)
    assert any(k.startswith("res/ptv_is") for k in o)
    for name in r:
        assert o[name] == r[name], name


def test_forward_matches_liboptv_reference_and_stepwise_api(tmp_path):
    oc, _ = cavity_control()
    ov, _ = cavity_volume()
    ocs, _ = cavity_cals()
    prepare(tmp_path)
    run(tmp_path, opar, otrk, oc, ov, ocs, backward=False, stepwise=True)
    for f in FRAMES:
        for kind in ("rt_is", "ptv_is", "added"):
            assert (tmp_path / "res" / f"{kind}.{f}").read_bytes() == (
                REF / "forward" / f"{kind}.{f}"
            ).read_bytes(), f"{kind}.{f}"


@pytest.mark.parametrize("backward", [False, True])
def test_any_naming_works_like_optv(tmp_path, backward):
    # Other base names than rt_is / ptv_is / added, in two folders: optv reads the particles
    # from <corres>.N and writes <corres>.N, <linkage>.N, <prio>.N; so must openptv.
    naming = {"corres": b"res/particles", "linkage": b"links/linkage", "prio": b"res/prio"}
    oc, rc = cavity_control()
    ov, rv = cavity_volume()
    ocs, rcs = cavity_cals()
    for side, lib, trk, cpar, vpar, cals, names in [
        ("o", opar, otrk, oc, ov, ocs, {k: v.decode() for k, v in naming.items()}),
        ("r", rpar, rtrk, rc, rv, rcs, naming),
    ]:
        root = tmp_path / side
        prepare(root)
        (root / "links").mkdir()
        for f in FRAMES:
            (root / "res" / f"rt_is.{f}").rename(root / "res" / f"particles.{f}")
        old = os.getcwd()
        os.chdir(root)
        try:
            tpar, spar = params(lib)
            t = trk.Tracker(cpar, vpar, tpar, spar, cals, naming=names)
            t.full_forward()
            if backward:
                t.full_backward()
        finally:
            os.chdir(old)
    o, r = tree(tmp_path / "o"), tree(tmp_path / "r")
    assert sorted(o) == sorted(r)
    assert "links/linkage.10001" in o and "res/prio.10001" in o
    assert not any(k.startswith("res/rt_is") or k.startswith("res/ptv_is") for k in o)
    for name in r:
        assert o[name] == r[name], name
