"""openptv.distributed on a LocalCluster of 2 worker processes.

References: the `openptv` command itself (`openptv run`, `openptv synth`, `openptv score`;
OPENPTV_BIN, exported by tools/test_python.sh), on data/test_cavity (whose `openptv run`
equals liboptv 0.3.2, crates/openptv-cli/tests/run_pipeline.rs) and on synthetic
experiments with ground truth made by `openptv synth` at test time.
"""

from __future__ import annotations

import filecmp
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import CAVITY, REPO

distributed = pytest.importorskip("distributed", reason="openptv[dask] not installed")

from openptv import _openptv  # noqa: E402
from openptv import distributed as odist  # noqa: E402
from openptv.synth import match  # noqa: E402


def _bin() -> str:
    cand = [os.environ.get("OPENPTV_BIN", "")]
    tdir = os.environ.get("CARGO_TARGET_DIR", str(REPO / "target"))
    cand.append(os.path.join(tdir, "release", "openptv"))
    for c in cand:
        if c and os.access(c, os.X_OK):
            return c
    pytest.skip("the openptv command is not built (tools/test_python.sh builds it)")


def openptv(*args: Any) -> str:
    r = subprocess.run([_bin(), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def tree(root: Path) -> dict[str, Path]:
    """Every file under ``root`` (relative names), the output lock excepted."""
    out = {}
    for dirpath, _, files in os.walk(root):
        for f in files:
            p = Path(dirpath) / f
            rel = str(p.relative_to(root))
            if f != ".openptv.lock":
                out[rel] = p
    return out


def assert_same_files(ref: Path, got: Path) -> None:
    a, b = tree(ref), tree(got)
    assert sorted(a) == sorted(b), (sorted(set(a) ^ set(b)))[:10]
    differ = [k for k in a if not filecmp.cmp(a[k], b[k], shallow=False)]
    assert not differ, differ[:10]


@pytest.fixture(scope="module")
def client():
    cluster = odist.local_cluster(2, threads=1)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def synth50(tmp_path_factory) -> Path:
    """A 50-frame synthetic experiment (3 cameras of 256 x 256 px, 300 particles)."""
    exp = tmp_path_factory.mktemp("synth50") / "exp"
    openptv("synth", exp, "--rig", "plane3", "--particles", 300, "--frames", 50, "--seed", 3)
    return exp


@pytest.fixture(scope="module")
def synth50_reference(synth50: Path, tmp_path_factory) -> Path:
    ref = tmp_path_factory.mktemp("ref50")
    openptv("run", synth50, "--out", ref)
    return ref


def test_core_package_imports_without_dask():
    code = textwrap.dedent(
        """
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("dask", "distributed"):
                    raise ImportError("hidden")
        sys.meta_path.insert(0, Block())
        import openptv, openptv.distributed
        try:
            openptv.distributed.local_cluster(1)
        except ImportError as e:
            assert "openptv[dask]" in str(e), e
        else:
            raise SystemExit("no ImportError")
        """
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_plan_chunks_overlap_and_cover():
    assert odist.plan_chunks(1, 40, 24, 8) == [(1, 24), (17, 40)]
    assert odist.plan_chunks(1, 40, 100, 8) == [(1, 40)]
    p = odist.plan_chunks(10, 109, 30, 6)
    assert p[0][0] == 10 and p[-1][1] == 109
    for (a0, b0), (a1, b1) in zip(p, p[1:]):
        assert b0 - a1 + 1 == 6 and b1 - a1 + 1 <= 30 and b0 - a0 + 1 <= 30
    assert odist.plan_chunks(0, 9, 5, 0) == [(0, 4), (5, 9)]
    with pytest.raises(ValueError):
        odist.plan_chunks(0, 9, 4, 4)


def test_liboptv_method_on_test_cavity_equals_openptv_run(client, tmp_path):
    ref, got = tmp_path / "ref", tmp_path / "got"
    openptv("run", CAVITY, "--first", 10000, "--last", 10004, "--out", ref)
    seen = []
    s = odist.run(CAVITY, 10000, 10004, client=client, out=got, frames_per_task=1,
                  progress=lambda d, t, i: seen.append((d, t, i["stage"])))  # fmt: skip
    assert s["tasks"] == 5 and s["skipped"] == 0
    assert [x[0] for x in seen if x[2] == "sequence"] == [1, 2, 3, 4, 5]
    assert seen[-1][2] == "track"
    assert_same_files(ref, got)
    assert not (got / odist.STAGE_DIR).exists()
    # Against liboptv 0.3.2's own files of the same run (the backward pass's).
    ref_files = sorted((CAVITY / "reference_liboptv" / "backward").iterdir())
    assert len(ref_files) == 15  # rt_is, ptv_is, added of 5 frames
    for f in ref_files:
        assert (got / "res" / f.name).read_bytes() == f.read_bytes(), f.name


def test_command_line_local_cluster(tmp_path):
    ref, got = tmp_path / "ref", tmp_path / "got"
    openptv("run", CAVITY, "--first", 10000, "--last", 10004, "--out", ref)
    r = subprocess.run(
        [sys.executable, "-m", "openptv.distributed", "run", str(CAVITY), "--first", "10000",
         "--last", "10004", "--out", str(got), "--local", "2", "--frames-per-task", "2"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.startswith("sequence: ")]
    assert [x.split()[1] for x in lines] == ["1/3", "2/3", "3/3"], r.stderr
    assert "frames 10000..10004, liboptv: 3 tasks run" in r.stdout
    assert_same_files(ref, got)
    bad = subprocess.run([sys.executable, "-m", "openptv.distributed", "run", str(CAVITY)],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "--local" in bad.stderr


def test_liboptv_method_50_frames_equals_openptv_run(client, synth50, synth50_reference,
                                                     tmp_path):  # fmt: skip
    got = tmp_path / "got"
    s = odist.run(synth50, client=client, out=got, frames_per_task=5)
    assert s["tasks"] == 10 and s["frames"] == (10000, 10049)
    assert_same_files(synth50_reference, got)


def test_rerun_resumes_from_complete_frames(client, synth50, synth50_reference, tmp_path):
    """An interrupted run: frames without their marker (or half-written) are redone, the
    others kept; the result is the same."""
    got = tmp_path / "got"
    odist.run(synth50, client=client, out=got, frames_per_task=10, keep_stage=True)
    stage = got / odist.STAGE_DIR / "liboptv"
    for frame in range(10020, 10027):
        (stage / "done" / str(frame)).unlink()
        rt = stage / "res" / f"rt_is.{frame}"
        rt.write_bytes(rt.read_bytes()[:40])  # as a run killed mid-write would not leave it
    (stage / "res" / "rt_is.10021.1234.deadbeef.tmp").write_text("junk")
    s = odist.run(synth50, client=client, out=got, frames_per_task=10)
    assert s["skipped"] == 43 and s["tasks"] == 1
    (got / odist.STAGE_DIR).exists() and pytest.fail("staging folder left")
    assert_same_files(synth50_reference, got)


def test_a_worker_killed_mid_run_costs_only_its_task(client, synth50, synth50_reference,
                                                     tmp_path):  # fmt: skip
    got = tmp_path / "got"
    killed: dict[str, Any] = {}

    def kill_one(done: int, total: int, info: dict[str, Any]) -> None:
        if killed or info["stage"] != "sequence":
            return
        busy = [w for w, tasks in client.processing().items() if tasks]
        pids = client.run(os.getpid)
        victim = busy[0] if busy else next(iter(pids))
        os.kill(pids[victim], signal.SIGKILL)
        killed.update(done=done, total=total, worker=victim, pid=pids[victim],
                      busy=bool(busy))  # fmt: skip

    s = odist.run(synth50, client=client, out=got, frames_per_task=1, progress=kill_one)
    assert killed and killed["done"] < killed["total"], killed
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
    assert s["tasks"] == 50
    assert_same_files(synth50_reference, got)
    client.wait_for_workers(2, timeout=60)


# ---- STB over chunks -------------------------------------------------------------------


def _scores(exp: Path, res: Path, out: Path) -> dict[str, Any]:
    openptv("score", exp, "--results", res, "--json", out)
    return json.loads(out.read_text())["scores"]


def _truth(exp: Path, frame: int) -> tuple[np.ndarray, np.ndarray]:
    rows = (exp / "truth" / f"truth.{frame}").read_text().split("\n")[1:]
    a = np.array([[float(v) for v in r.split()[:4]] for r in rows if r.strip()])
    return a[:, 0].astype(int), a[:, 1:4]


def correct_links(exp: Path, res: Path, frame: int) -> set[int]:
    """Ids of the true particles whose link ``frame`` -> ``frame + 1`` is in ``ptv_is``
    (both ends matched to the particle, as `openptv score` matches)."""
    ids = []
    for f in (frame, frame + 1):
        tid, tpos = _truth(exp, f)
        links = _openptv.read_links(str(res / f"ptv_is.{f}"))
        pos = np.array([r[2:5] for r in links]).reshape(-1, 3)
        of = match(tpos, pos, 0.5)["truth_of_point"]
        ids.append(([tid[i] if i >= 0 else -1 for i in of], [r[1] for r in links]))
    (a, nxt), (b, _) = ids
    return {a[i] for i, j in enumerate(nxt) if a[i] >= 0 and 0 <= j < len(b) and b[j] == a[i]}


def test_stb_over_chunks_scores_as_the_single_run(client, tmp_path):
    exp = tmp_path / "exp"
    openptv("synth", exp, "--rig", "plane3", "--particles", 300, "--frames", 40, "--seed", 5)
    single, chunked = tmp_path / "single", tmp_path / "chunked"
    openptv("run", exp, "--method", "stb", "--out", single)
    s = odist.run(exp, client=client, method="stb", out=chunked, overlap=8)
    assert s["chunks"] == [(10000, 10023), (10016, 10039)]
    a = _scores(exp, single / "res", tmp_path / "a.json")
    b = _scores(exp, chunked / "res", tmp_path / "b.json")
    assert abs(a["recall"] - b["recall"]) <= 0.005, (a["recall"], b["recall"])
    assert abs(a["ghost_fraction"] - b["ghost_fraction"]) <= 0.005
    assert b["links"]["precision"] >= a["links"]["precision"] - 0.005
    # No trajectory the single run keeps whole across a cut is broken there (the link
    # from the cut frame to the next, where the chunks are joined).
    assert len(s["cuts"]) == 1
    for cut, alive_before, _, joined in s["cuts"]:
        assert cut == 10022 and joined >= alive_before - 5
        whole = correct_links(exp, single / "res", cut)
        kept = correct_links(exp, chunked / "res", cut)
        assert len(whole) > 250 and whole - kept == set(), (cut, len(whole), len(kept))
    # One file set as `openptv run --method stb` writes it.
    assert sorted(tree(single)) == sorted(tree(chunked))
