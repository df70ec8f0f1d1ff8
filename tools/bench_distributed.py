#!/usr/bin/env python3
"""Benchmark of openptv.distributed (docs/distributed.md): wall time of STB (and the
liboptv method) with 1 and 2 workers of a LocalCluster, each worker one task at a time on
THREADS threads (default 1: the speed-up of the workers, not of rayon inside them), on an
`openptv synth` sequence, with the single-machine `openptv run --method stb` (same
threads) as the reference and every result scored against the ground truth by
`openptv score`.

Per run: wall seconds, the load average before it (the machine may be shared: contended
timings are marked by it), STB's per-chunk task seconds and the setup / stitch seconds,
and recall, ghost fraction, link precision / recall. From the per-chunk costs the script
projects the wall time with N workers: setup + (frames - overlap) / N + overlap frames
per chunk at the measured cost per frame, + stitch.

usage: PYTHON=venv/bin/python tools/bench_distributed.py [WORK_DIR]
env:   OPENPTV_BIN (default target/release/openptv), RIG (plane3), PARTICLES (1200),
       FRAMES (60), SEED (1), OVERLAP (8), THREADS (1), METHODS ("stb liboptv"),
       WORKERS ("1 2")
Run it with `tools/test_python.sh`'s venv (openptv and dask[distributed] installed), e.g.
  OPENPTV_PY_VENV=target/venv-py tools/test_python.sh -k plan_chunks   # builds + installs
  target/venv-py/bin/python tools/bench_distributed.py /tmp/bench_dist
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = os.environ.get("OPENPTV_BIN") or str(
    Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "openptv"
)
RIG = os.environ.get("RIG", "plane3")
PARTICLES = int(os.environ.get("PARTICLES", "1200"))
FRAMES = int(os.environ.get("FRAMES", "60"))
SEED = int(os.environ.get("SEED", "1"))
OVERLAP = int(os.environ.get("OVERLAP", "8"))
THREADS = int(os.environ.get("THREADS", "1"))
METHODS = os.environ.get("METHODS", "stb liboptv").split()
WORKERS = [int(w) for w in os.environ.get("WORKERS", "1 2").split()]


def load() -> str:
    return open("/proc/loadavg").read().split()[0]


def sh(*args: object, env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit(f"{args}: {r.stdout}{r.stderr}")
    return time.perf_counter() - t0


def score(exp: Path, res: Path, work: Path, name: str) -> dict:
    f = work / f"score_{name}.json"
    sh(BIN, "score", exp, "--results", res, "--json", f)
    return json.loads(f.read_text())["scores"]


def main() -> None:
    import distributed

    from openptv import distributed as odist

    work = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="bench_dist."))
    work.mkdir(parents=True, exist_ok=True)
    exp = work / "exp"
    if not (exp / "truth" / "synth.json").exists():
        sh(BIN, "synth", exp, "--rig", RIG, "--particles", PARTICLES, "--frames", FRAMES,
           "--seed", SEED)  # fmt: skip
    env = dict(os.environ, RAYON_NUM_THREADS=str(THREADS))
    rows = []
    per_frame = None
    for method in METHODS:
        ref = work / f"single_{method}"
        args = ["run", exp, "--out", ref, "--quiet"]
        if method != "liboptv":
            args += ["--method", method]
        l0 = load()
        wall = sh(BIN, *args, env=env)
        res = ref / "res"
        rows.append((method, "single (openptv run)", wall, l0, score(exp, res, work, f"single_{method}"), None))
        for n in WORKERS:
            cluster = odist.local_cluster(n, threads=THREADS)
            client = distributed.Client(cluster)
            client.wait_for_workers(n)
            out = work / f"{method}_{n}w"
            l0 = load()
            t0 = time.perf_counter()
            s = odist.run(exp, client=client, method=method, out=out, overlap=OVERLAP)
            wall = time.perf_counter() - t0
            client.close()
            cluster.close()
            sc = score(exp, out / "res", work, f"{method}_{n}w")
            rows.append((method, f"{n} worker(s)", wall, l0, sc, s))
            if method == "stb" and n == WORKERS[-1]:
                (a, b) = s["chunks"][0]
                per_frame = s["task_s"][0] / (b - a + 1), s["setup_s"], s.get("stitch_s", 0.0)
    print(f"openptv.distributed: {RIG} {PARTICLES} particles, {FRAMES} frames, seed {SEED}, "
          f"overlap {OVERLAP}, {THREADS} thread(s) per worker, {os.cpu_count()} cores; work {work}")  # fmt: skip
    print("| method | run | wall s | load before | recall | ghosts | link precision | link recall | chunk task s | setup s | stitch s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for method, name, wall, l0, sc, s in rows:
        lk = sc.get("links") or {}
        tasks = " ".join(f"{t:.1f}" for t in s["task_s"]) if s and method != "liboptv" else "-"
        setup = f"{s['setup_s']:.1f}" if s and "setup_s" in s else "-"
        stitch = f"{s['stitch_s']:.2f}" if s and "stitch_s" in s else "-"
        print(f"| {method} | {name} | {wall:.1f} | {l0} | {sc['recall']:.4f} | {sc['ghost_fraction']:.4f} | "
              f"{lk.get('precision', 0):.4f} | {lk.get('recall', 0):.4f} | {tasks} | {setup} | {stitch} |")  # fmt: skip
    for method in METHODS:
        w = {name: wall for m, name, wall, *_ in rows if m == method}
        if "1 worker(s)" in w and "2 worker(s)" in w:
            print(f"{method}: speed-up 2 workers / 1 worker {w['1 worker(s)'] / w['2 worker(s)']:.2f}, "
                  f"2 workers / single run {w['single (openptv run)'] / w['2 worker(s)']:.2f}")  # fmt: skip
    if per_frame is not None:
        c, setup, stitch = per_frame
        print(f"STB projection from the measured costs ({c:.2f} s per chunk frame, setup {setup:.1f} s, "
              f"stitch {stitch:.2f} s):")  # fmt: skip
        for n in (1, 2, 4, 8, 16, 32):
            frames = (FRAMES - OVERLAP) / n + OVERLAP if n > 1 else FRAMES
            print(f"  {n:>2} workers: {setup + c * frames + stitch:7.1f} s (chunks of {frames:.0f} frames)")


if __name__ == "__main__":
    main()
