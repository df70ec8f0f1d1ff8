"""The Pythonic layer (openptv.Experiment) on a copy of test_cavity: the sequence stage
writes the same _targets and rt_is files as liboptv 0.3.2 driven PyPTV's way
(data/test_cavity/reference_liboptv, tools/liboptv_reference.py), tracking the same
rt_is/ptv_is/added; projections and triangulation against optv; progress callbacks."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import openptv
from conftest import CAVITY

REF = CAVITY / "reference_liboptv"


@pytest.fixture
def exp(tmp_path):
    shutil.copytree(CAVITY, tmp_path / "exp", ignore=shutil.ignore_patterns("reference_liboptv"))
    (tmp_path / "exp" / "res").mkdir(exist_ok=True)
    e = openptv.Experiment(tmp_path / "exp")
    e.sequence_params.set_first(10000)  # sequence.par says 10001; the reference has 10000-10004
    return e


def test_sequence_and_tracking_write_liboptv_files(exp):
    calls = []
    pos = exp.sequence(progress=lambda *a: calls.append(a))
    assert [c[1] for c in calls] == list(exp.frames) and calls[-1][2:] == (5, 5)
    root = exp.path
    for f in exp.frames:
        assert pos[f].shape[1] == 3 and len(pos[f]) > 900
        got = open(f"{root}/res/rt_is.{f}", "rb").read()
        assert got == (REF / "sequence" / f"rt_is.{f}").read_bytes(), f
        for cam in range(1, 5):
            got = open(f"{root}/img/cam{cam}.{f}_targets", "rb").read()
            assert got == (REF / "detect" / f"cam{cam}.{f}_targets").read_bytes(), (cam, f)
    exp.track()
    for f in exp.frames:
        for kind in ("rt_is", "ptv_is", "added"):
            got = open(f"{root}/res/{kind}.{f}", "rb").read()
            assert got == (REF / "forward" / f"{kind}.{f}").read_bytes(), (kind, f)
    traj = exp.trajectories()
    total = sum(int(open(f"{root}/res/ptv_is.{f}").readline()) for f in exp.frames)
    assert traj.shape == (total, 5)
    ids, counts = np.unique(traj[:, 0], return_counts=True)
    assert counts.max() == 5  # some particles are tracked through all 5 frames
    # consecutive frames within a trajectory
    for i in ids[counts > 1][:50]:
        fr = traj[traj[:, 0] == i, 1]
        assert np.all(np.diff(fr) == 1)


def test_project_and_triangulate_round_trip(exp):
    pts = np.array([[0.0, 0.0, 0.0], [10.0, 20.0, 5.0], [-30.0, -15.0, -10.0]])
    pix = exp.project(pts)
    assert pix.shape == (4, 3, 2)
    pos, skew = exp.triangulate(pix.transpose(1, 0, 2))
    # spec 5.9: liboptv recovers these points to ~1e-4 mm with skew ~2e-5 mm
    np.testing.assert_allclose(pos, pts, atol=2e-4)
    assert np.all(skew < 1e-4)
    missing = pix.transpose(1, 0, 2).copy()
    missing[0, 2] = np.nan  # camera 3 does not see point 0
    pos2, _ = exp.triangulate(missing)
    np.testing.assert_allclose(pos2[0], pts[0], atol=2e-3)


def test_missing_parameter_file_names_the_file(tmp_path):
    shutil.copytree(CAVITY / "parameters", tmp_path / "parameters")
    (tmp_path / "parameters" / "criteria.par").unlink()
    with pytest.raises(openptv.errors.MissingFileError, match="criteria.par"):
        openptv.Experiment(tmp_path)
