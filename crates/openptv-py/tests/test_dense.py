"""IPR and STB from Python (openptv.ipr, openptv.stb) on synthetic sequences with known
truth (openptv.synth, the core's synth: reference values are the generated positions),
and the experiment-folder entry points against the array ones on test_cavity.

Bars as the core's and the CLI's STB tests (crates/openptv/src/stb/tests.rs,
crates/openptv-cli/tests/stb_cli.rs): recall >= 0.97, ghosts <= 0.02 at this density.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import openptv
from conftest import CAVITY

FRAMES = 6


@pytest.fixture(scope="module")
def cavity():
    return openptv.Experiment(CAVITY)


@pytest.fixture(scope="module")
def seq(cavity):
    """300 particles in test_cavity's cameras, 6 frames at 0.3 mm/frame (<= 2.3 px)."""
    return openptv.synth.sequence(
        cavity.cals, cavity.control, cavity.volume, 300, FRAMES, seed=3, speed=0.3
    )


def test_synth_sequence_shapes_and_motion(cavity, seq):
    images, truth = seq
    assert len(images) == FRAMES and len(truth) == FRAMES
    assert all(len(f) == 4 for f in images)
    assert images[0][0].dtype == np.uint8 and images[0][0].shape == (1024, 1280)
    step = np.linalg.norm(truth[1] - truth[0], axis=1)
    assert 0 < step.max() <= 0.3 + 1e-9
    # the projections of the truth are bright in the images (particles are rendered there)
    px = cavity.project(truth[0][:20])
    vals = [images[0][0][int(y), int(x)] for x, y in px[0]]
    assert np.median(vals) > 40  # background 20, peaks 60..220


def test_params_defaults_and_unknown_names():
    d = openptv.ipr.default_params()
    assert d["outer_loops"] == 6 and d["sigma_px"] == [1.2]
    s = openptv.stb.default_params()
    assert s["long_len"] == 3 and s["residual_ipr"]["outer_loops"] == 3
    with pytest.raises(ValueError, match="unknown IPR parameter"):
        openptv.ipr.reconstruct([np.zeros((4, 4))] * 2, [[0.0] * 19] * 2, [4] * 9, [0] * 12,
                                not_a_param=1)


def test_bad_image_shape(cavity):
    with pytest.raises(ValueError, match="shape"):
        openptv.ipr.reconstruct([np.zeros((10, 10), np.uint8)] * 4, cavity.cals,
                                cavity.control, cavity.volume)


def test_ipr_reconstructs_synth_frame(cavity, seq):
    images, truth = seq
    rec = openptv.ipr.reconstruct(images[0], cavity.cals, cavity.control, cavity.volume)
    assert rec.positions.shape == (len(rec), 3)
    assert rec.pixels.shape == (len(rec), 4, 2) and rec.amplitudes.shape == (len(rec), 4)
    assert rec.loops and rec.loops[0]["cameras"] == [0, 1, 2, 3]
    m = openptv.synth.match(truth[0], rec.positions)
    assert m["recall"] >= 0.97 and m["ghost_fraction"] <= 0.02, m
    assert m["rms_mm"] < 0.05


@pytest.fixture(scope="module")
def stb_res(cavity, seq):
    return openptv.stb.run(seq[0], cavity.cals, cavity.control, cavity.volume)


def test_stb_tracks_synth_sequence(seq, stb_res):
    images, truth = seq
    res = stb_res
    assert len(res.frames) == FRAMES and res.tracks
    assert all(len(t) >= 4 for t in res.tracks)
    for k in range(FRAMES):
        m = openptv.synth.match(truth[k], res.positions(k))
        assert m["recall"] >= 0.97 and m["ghost_fraction"] <= 0.02, (k, m)
    # links: consecutive points of a track are the same true particle
    good = total = 0
    for t in res.tracks:
        ids = [openptv.synth.match(truth[t.start + j], t.positions[j:j + 1])["truth_of_point"][0]
               for j in range(len(t))]
        for a, b in zip(ids, ids[1:]):
            total += 1
            good += a >= 0 and a == b
    assert good / total >= 0.98
    traj = res.trajectories()
    assert traj.shape == (sum(len(t) for t in res.tracks), 5)


def test_stb_parameters_reach_the_core(cavity, seq):
    images, _ = seq
    a = openptv.stb.run(images[:5], cavity.cals, cavity.control, cavity.volume, min_len=5)
    assert a.tracks and all(len(t) == 5 for t in a.tracks)
    b = openptv.stb.run(images[:3], cavity.cals, cavity.control, cavity.volume,
                        backward=False, residual_ipr={"outer_loops": 1})
    assert b.backward == [] and a.backward


def test_stb_passes(cavity, seq, stb_res):
    """Multi-pass STB from Python: pass 2 runs backward over the frames below its window,
    keeps the bars on every frame and recalls at least what one pass does (the core's
    `second_pass_backward_in_time` on a smaller case)."""
    images, truth = seq
    res = openptv.stb.run(images, cavity.cals, cavity.control, cavity.volume,
                          passes=2, pass_window=3)
    assert [[s["frame"] for s in p] for p in res.passes] == [[2, 1, 0]]
    assert stb_res.passes == []
    rec = []
    for r in (stb_res, res):
        ms = [openptv.synth.match(truth[k], r.positions(k)) for k in range(FRAMES)]
        rec.append(sum(m["recall"] for m in ms))
        assert all(m["recall"] >= 0.97 and m["ghost_fraction"] <= 0.02 for m in ms), ms
    assert rec[1] >= rec[0], rec


@pytest.fixture(scope="module")
def synth_exp(tmp_path_factory, seq):
    """An experiment folder of the synth sequence: test_cavity's parameters and cameras,
    the synth images as 8-bit TIFF img/camN.FRAME, frames 10000-10005."""
    iio = pytest.importorskip("imageio.v3")
    root = tmp_path_factory.mktemp("synth") / "exp"
    shutil.copytree(CAVITY, root, ignore=shutil.ignore_patterns("reference_liboptv", "img"))
    (root / "img").mkdir()
    for k, frame in enumerate(seq[0]):
        for cam, img in enumerate(frame):
            iio.imwrite(root / "img" / f"cam{cam + 1}.{10000 + k}", img, extension=".tif")
    return root


def test_ipr_experiment_equals_arrays(synth_exp, seq):
    exp = openptv.Experiment(synth_exp)
    out = synth_exp / "ipr"
    got = openptv.ipr.run_experiment(synth_exp, 10000, 10000, out=out)
    images = [exp.read_image(cam, 10000) for cam in range(4)]
    assert all(np.array_equal(a, b) for a, b in zip(images, seq[0][0]))
    ref = openptv.ipr.reconstruct(images, exp.cals, exp.control, exp.volume)
    assert np.array_equal(got[10000].positions, ref.positions)
    rows = np.loadtxt(out / "rt_is.10000", skiprows=1)
    assert rows.shape[0] == len(ref) > 250
    np.testing.assert_allclose(rows[:, 1:4], ref.positions, atol=5e-4)  # written %.3f


def test_stb_experiment_writes_files(synth_exp, stb_res):
    out = synth_exp / "stb"
    last = 10000 + FRAMES - 1
    res = openptv.stb.run_experiment(synth_exp, 10000, last, out=out)
    assert res.first == 10000 and len(res.frames) == FRAMES
    ref = stb_res  # the same images through the array entry point
    assert len(ref.tracks) == len(res.tracks) > 250
    for a, b in zip(ref.tracks, res.tracks):
        assert a.start == b.start and np.array_equal(a.positions, b.positions)
    for k, f in enumerate(range(10000, last + 1)):
        n = int(open(out / f"rt_is.{f}").readline())
        assert n == len(res.positions(k))
        assert int(open(out / f"ptv_is.{f}").readline()) == n
    csv = np.loadtxt(out / "trajectories.csv", delimiter=",", skiprows=1).reshape(-1, 5)
    np.testing.assert_allclose(csv, res.trajectories(), atol=5e-5)
    assert (out / "stb_frames.csv").read_text().startswith("frame,predicted")



def test_experiment_run_dense_configures_itself(synth_exp, seq):
    """``Experiment.run_dense("stb")`` (``openptv run --method stb``) with no setting
    given: the particle image width is measured per camera (synth draws sigma 0.9-1.5
    px), the cameras are exact so no self-calibration is used, and the tracks recall the
    synth truth with few ghosts (the CLI test's bars)."""
    out = synth_exp / "dense"
    s = openptv.Experiment(synth_exp).run_dense("stb", 10000, 10000 + FRAMES - 1, out=out)
    assert len(s["rows"]) == FRAMES and s["tracks"] > 250
    assert all(0.8 <= x <= 1.8 for x in s["sigma_px"]), s["sigma_px"]
    assert not s["self_calibrated"]
    for k, f in enumerate(range(10000, 10000 + FRAMES)):
        rows = np.loadtxt(out / f"rt_is.{f}", skiprows=1).reshape(-1, 8)
        assert rows.shape[0] == s["rows"][k]
        m = openptv.synth.match(seq[1][k], rows[:, 1:4])
        assert m["recall"] >= 0.97 and m["ghost_fraction"] <= 0.02, (f, m)
    with pytest.raises(ValueError, match="method"):
        openptv.Experiment(synth_exp).run_dense("tomo", out=out)
