"""openptv.postprocess on liboptv 0.3.2's backward-pass ptv_is files of test_cavity: the
filtered table keeps every point of openptv.trajectories (same ids, frames, measured
positions), and flowtracks 1.8.0 reads our HDF5 files back as the same trajectories (its
own reader, flowtracks.io.trajectories_table, and its Scene)."""

from __future__ import annotations

import numpy as np
import pytest

import openptv
from openptv import postprocess as pp

from conftest import CAVITY

RES = CAVITY / "reference_liboptv" / "backward"


def filtered(**kw):
    return pp.table(RES, 10000, 10004, half_window=2, noise=0.02, **kw)


def test_filtered_table_keeps_every_point():
    raw = openptv.trajectories.table(RES, 10000, 10004)
    t, noise, h = filtered()
    assert (noise, h) == (0.02, 2)
    assert t.shape == (len(raw), len(pp.COLUMNS))
    np.testing.assert_array_equal(t[:, :2], raw[:, :2])
    np.testing.assert_array_equal(t[:, 11:14], raw[:, 2:5])
    # A cubic through at most 5 points: residuals tiny for trajectories of <= 4 points.
    assert np.nanmax(t[:, 14]) < 10.0
    g, _, _ = filtered(gradient_radius=15.0)
    assert g.shape[1] == len(pp.COLUMNS) + len(pp.GRADIENT_COLUMNS)
    has = g[:, -1] > 0
    assert has.mean() > 0.5
    div = g[has, 16] + g[has, 20] + g[has, 24]
    np.testing.assert_allclose(g[has, 25], div, rtol=1e-12, atol=1e-15)
    with pytest.raises(openptv.errors.OpenPTVError, match="7 frames"):
        pp.table(RES, 10000, 10004)


def _read_flowtracks(h5):
    from flowtracks.io import trajectories_table

    return {int(tr.trajid()): tr for tr in trajectories_table(str(h5))}


@pytest.mark.parametrize("kind", ["raw", "filtered"])
def test_flowtracks_reads_our_hdf5(tmp_path, kind):
    from flowtracks.scene import Scene

    t = openptv.trajectories.table(RES, 10000, 10004) if kind == "raw" else filtered()[0]
    h5 = tmp_path / "traj.h5"
    pp.save_flowtracks_hdf5(h5, t)
    got = _read_flowtracks(h5)
    want = pp.trajectories(t)
    assert sorted(got) == sorted(want)
    for k, rows in want.items():
        tr = got[k]
        np.testing.assert_array_equal(tr.time(), rows[:, 1].astype(int))
        # flowtracks works in metres.
        np.testing.assert_allclose(tr.pos() * 1000.0, rows[:, 2:5], rtol=1e-15, atol=1e-12)
        np.testing.assert_allclose(tr.velocity() * 1000.0, rows[:, 5:8], rtol=1e-15,
                                   atol=1e-12)
        np.testing.assert_allclose(tr.accel() * 1000.0, rows[:, 8:11], rtol=1e-15,
                                   atol=1e-12)
        if kind == "filtered":
            np.testing.assert_array_equal(tr.flags(), rows[:, 15].astype(int))
    # The Scene (frame and trajectory access) sees the same trajectories.
    scene = Scene(str(h5))
    n = 0
    for tr in scene.iter_trajectories():
        rows = want[int(tr.trajid())]
        np.testing.assert_allclose(tr.pos() * 1000.0, rows[:, 2:5], rtol=1e-15, atol=1e-12)
        n += 1
    assert n == len(want)
