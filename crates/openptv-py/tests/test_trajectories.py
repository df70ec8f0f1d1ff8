"""openptv.trajectories on liboptv 0.3.2's backward-pass ptv_is files of test_cavity,
against flowtracks 1.8.0's trajectories of the same files
(data/test_cavity/reference_flowtracks/trajectories.csv, tools/gen_flowtracks_fixture.py;
flowtracks gives metres and forward-difference velocities)."""

from __future__ import annotations

import numpy as np
import pytest

import openptv
from openptv import errors

from conftest import CAVITY

RES = CAVITY / "reference_liboptv" / "backward"


def flowtracks_reference(min_len: int) -> dict[int, np.ndarray]:
    ref = np.loadtxt(CAVITY / "reference_flowtracks" / "trajectories.csv", delimiter=",",
                     skiprows=1)
    out = {}
    for tid in np.unique(ref[:, 0]).astype(int):
        rows = ref[ref[:, 0] == tid]
        if len(rows) >= min_len:
            out[tid] = rows
    return out


def test_same_trajectories_as_flowtracks():
    want = flowtracks_reference(2)
    got = openptv.trajectories.load(RES, 10000, 10004, min_len=2)
    assert [t.trajid for t in got] == sorted(want)
    for t in got:
        w = want[t.trajid]
        np.testing.assert_array_equal(t.frames, w[:, 1].astype(int))
        np.testing.assert_allclose(t.pos / 1000.0, w[:, 2:5], rtol=0, atol=1e-15)
        # flowtracks' forward difference at every point but the last.
        fwd = np.diff(t.pos, axis=0) / 1000.0
        np.testing.assert_allclose(fwd, w[:-1, 5:8], rtol=0, atol=1e-12)
        # Ours: numpy's gradient of the positions, then of the velocities.
        np.testing.assert_allclose(t.vel, np.gradient(t.pos, axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(t.acc, np.gradient(t.vel, axis=0), rtol=0, atol=1e-12)


def test_table_columns_and_frame_rate():
    per_frame = openptv.trajectories.table(RES, 10000, 10004, min_len=3)
    per_s = openptv.trajectories.table(RES, 10000, 10004, min_len=3, frame_rate=50.0)
    assert per_frame.shape[1] == len(openptv.trajectories.COLUMNS) == 11
    np.testing.assert_array_equal(per_frame[:, :5], per_s[:, :5])
    np.testing.assert_allclose(per_s[:, 5:8], 50.0 * per_frame[:, 5:8], rtol=1e-15)
    np.testing.assert_allclose(per_s[:, 8:11], 2500.0 * per_frame[:, 8:11], rtol=1e-15)
    assert len(np.unique(per_frame[:, 0])) == len(flowtracks_reference(3))


def test_errors_name_the_file(tmp_path):
    with pytest.raises(errors.OpenPTVError) as e:
        openptv.trajectories.table(tmp_path, 10000, 10001)
    assert "ptv_is.10000" in str(e.value)
    with pytest.raises(ValueError):
        openptv.trajectories.table(RES, 10000, 10004, min_len=0)
    with pytest.raises(ValueError):
        openptv.trajectories.table(RES, 10000, 10004, frame_rate=-1.0)
