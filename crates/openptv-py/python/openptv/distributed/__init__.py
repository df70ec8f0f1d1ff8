"""Runs of an experiment's frame range on a Dask cluster (``dask.distributed``): the same
files as ``openptv run``, the work spread over the cluster's workers, the experiment and
the output folder on storage that every worker sees.

* ``method="liboptv"``: the sequence step (detection, correspondences, 3D positions) of
  a few frames per task on the workers, each frame's files written atomically into a
  staging folder with a marker once all are there; then tracking forward and backward in
  this process from those files, into the output folder: the files of ``openptv run``,
  byte for byte.
* ``method="stb"``: the setup (particle image model, volume self-calibration, motion)
  measured once over the whole range on a worker, as the single run does; the range cut
  into chunks overlapping by ``overlap`` frames, STB on each chunk on a worker (its tracks
  written to a chunk file atomically); the chunks' tracks stitched across the overlaps
  (``openptv::stb::stitch``) into one set of trajectories and STB's result files.
* ``method="ipr"``: IPR per frame, chunks of frames without overlap.

A task lost with its worker is redone by Dask on another worker (every task only writes
its own files, atomically, so a redone task leaves the same files). A run stopped before
its end leaves the staging folder ``OUT/.openptv-distributed/``; the next run with the
same experiment files and arguments skips what is complete there (frames with their
marker, chunks with their file). The staging folder is removed after a run completes.

Needs ``dask[distributed]`` (``pip install openptv[dask]``); the rest of the package does
not. Command line: ``python -m openptv.distributed run EXP_DIR ...``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import time
import uuid
from typing import Any, Callable

from .. import _openptv

__all__ = ["STAGE_DIR", "local_cluster", "plan_chunks", "run"]

#: The staging folder of a run, inside the output folder.
STAGE_DIR = ".openptv-distributed"

#: ``progress(done, total, info)`` after each finished task; ``info`` has ``first``,
#: ``last`` (its frames), ``seconds`` (since the run started) and ``stage``.
Progress = Callable[[int, int, dict[str, Any]], None]


def _dask() -> Any:
    try:
        import distributed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "openptv.distributed needs dask's distributed scheduler: pip install 'openptv[dask]'"
        ) from e
    return distributed


def _write_atomic(path: str, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file in the same folder, renamed
    over ``path`` once complete (readers see the old file or the whole new one)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = f"{path}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def plan_chunks(first: int, last: int, chunk: int, overlap: int) -> list[tuple[int, int]]:
    """Frame ranges (inclusive) of at most ``chunk`` frames covering ``first..last``,
    consecutive ones sharing exactly ``overlap`` frames, as equal in length as the frames
    allow. ``overlap`` 0: touching chunks."""
    n = last - first + 1
    if n <= 0:
        raise ValueError(f"last frame {last} is before first frame {first}")
    if overlap < 0 or chunk <= overlap:
        raise ValueError(f"need 0 <= overlap < chunk, got overlap {overlap}, chunk {chunk}")
    if chunk >= n:
        return [(first, last)]
    k = math.ceil((n - overlap) / (chunk - overlap))
    starts = [first + round(i * (n - overlap) / k) for i in range(k)]
    ends = [starts[i + 1] + overlap - 1 for i in range(k - 1)] + [last]
    return list(zip(starts, ends))


def _fingerprint(exp_dir: str, args: dict[str, Any]) -> str:
    """A hash of the run's arguments and of the experiment's parameter and calibration
    files (everything under ``parameters/`` and ``cal/``, names and bytes)."""
    h = hashlib.sha256(json.dumps(args, sort_keys=True).encode())
    for sub in ("parameters", "cal"):
        root = os.path.join(exp_dir, sub)
        for dirpath, dirnames, files in os.walk(root):
            dirnames.sort()
            for name in sorted(files):
                p = os.path.join(dirpath, name)
                h.update(os.path.relpath(p, exp_dir).encode() + b"\0")
                with open(p, "rb") as f:
                    h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


def _open_stage(out: str, name: str, fingerprint: str) -> str:
    """The staging folder ``out/.openptv-distributed/name`` of a run with ``fingerprint``:
    kept when an earlier run with the same fingerprint left it, else emptied."""
    stage = os.path.join(out, STAGE_DIR, name)
    manifest = os.path.join(stage, "manifest.json")
    try:
        with open(manifest) as f:
            same = json.load(f).get("fingerprint") == fingerprint
    except (OSError, ValueError):
        same = False
    if not same:
        shutil.rmtree(stage, ignore_errors=True)
        _write_atomic(manifest, json.dumps({"fingerprint": fingerprint}).encode())
    return stage


def _close_stage(out: str) -> None:
    shutil.rmtree(os.path.join(out, STAGE_DIR), ignore_errors=True)


# ---- tasks (run on the workers) -----------------------------------------------------


def _sequence_task(exp_dir: str, first: int, last: int, stage: str) -> dict[str, Any]:
    """The sequence step of ``first..last`` into ``stage``, then one marker per frame."""
    t0 = time.perf_counter()
    counts = _openptv.pipeline_sequence(exp_dir, first, last, stage)
    for frame, targets, points in counts:
        marker = {"targets": list(targets), "points": points}
        _write_atomic(os.path.join(stage, "done", str(frame)), json.dumps(marker).encode())
    return {"first": first, "last": last, "task_s": time.perf_counter() - t0}


def _setup_task(exp_dir: str, method: str, first: int, last: int, res: str,
                overrides: dict[str, Any], path: str) -> dict[str, Any]:  # fmt: skip
    s = _openptv.dense_setup_run(exp_dir, method, first, last, res, **overrides)
    _write_atomic(path, json.dumps(s).encode())
    return s


def _chunk_task(exp_dir: str, method: str, config: str, first: int, last: int, out: str,
                passes: int | None, marker: str | None) -> dict[str, Any]:  # fmt: skip
    t0 = time.perf_counter()
    r = _openptv.dense_chunk_run(exp_dir, method, config, first, last, out, passes)
    if marker is not None:
        _write_atomic(marker, json.dumps(r).encode())
    r.update(first=first, last=last, task_s=time.perf_counter() - t0)
    return r


# ---- driver -------------------------------------------------------------------------


def _gather(client: Any, futures: list[Any], total: int, done0: int, stage: str,
            t0: float, progress: Progress | None) -> list[dict[str, Any]]:  # fmt: skip
    """Waits for ``futures``, calling ``progress`` as each finishes; returns their results."""
    dd = _dask()
    out = []
    done = done0
    for fut in dd.as_completed(futures):
        r = fut.result()
        out.append(r)
        done += 1
        if progress is not None:
            info = {"stage": stage, "first": r["first"], "last": r["last"],
                    "seconds": time.perf_counter() - t0}  # fmt: skip
            progress(done, total, info)
    return out


def _workers(client: Any) -> int:
    return max(1, sum(client.nthreads().values()))


def run(
    exp_dir: Any,
    first: int | None = None,
    last: int | None = None,
    *,
    client: Any,
    method: str = "liboptv",
    out: Any = None,
    frames_per_task: int | None = None,
    chunk: int | None = None,
    overlap: int = 8,
    passes: int | None = None,
    tol_px: float = 2.5,
    end_margin: int = 1,
    progress: Progress | None = None,
    keep_stage: bool = False,
) -> dict[str, Any]:
    """Runs ``openptv run EXP_DIR --first F --last L --method M --out OUT`` on the Dask
    ``client``'s cluster, writing the same files into ``out`` (default: the experiment
    folder, as ``openptv run``; dense results under ``out/res``).

    Frames default to ``sequence.par``'s. liboptv: ``frames_per_task`` frames per task
    (default: about 4 tasks per worker, at most 50 frames). STB / IPR: chunks of at most
    ``chunk`` frames (default: one chunk per worker), STB's overlapping by ``overlap``
    frames, stitched with a tolerance of ``tol_px`` object-space pixels and the cut
    ``end_margin`` frames before each chunk's end; ``passes`` STB's passes (default 3).
    ``keep_stage`` keeps the staging folder after the run.

    Holds the output folder's lock (``openptv``'s one writer per folder) while it runs.
    Returns a summary dict: ``frames``, ``tasks`` (run now), ``skipped`` (complete from an
    earlier run), ``seconds``, per-task ``task_s``, and per method ``forward_steps`` /
    ``backward_steps`` (liboptv), ``tracks``, ``rows``, ``cuts`` (STB).
    """
    if method not in ("liboptv", "stb", "ipr"):
        raise ValueError(f"method must be 'liboptv', 'stb' or 'ipr', not {method!r}")
    exp_dir = os.path.abspath(os.fspath(exp_dir))
    from ..experiment import Experiment

    exp = Experiment(exp_dir)
    first = exp.frames.start if first is None else int(first)
    last = exp.frames.stop - 1 if last is None else int(last)
    if last < first:
        raise ValueError(f"last frame {last} is before first frame {first}")
    out = exp_dir if out is None else os.path.abspath(os.fspath(out))
    lock = _openptv.FolderLock(out, f"python -m openptv.distributed run {exp_dir} --method {method}")
    try:
        if method == "liboptv":
            return _run_liboptv(client, exp_dir, first, last, out, frames_per_task,
                                progress, keep_stage)  # fmt: skip
        return _run_dense(client, exp_dir, exp.num_cams, method, first, last, out, chunk,
                          overlap, passes, tol_px, end_margin, progress, keep_stage)  # fmt: skip
    finally:
        lock.release()


def _run_liboptv(client: Any, exp_dir: str, first: int, last: int, out: str,
                 frames_per_task: int | None, progress: Progress | None,
                 keep_stage: bool) -> dict[str, Any]:  # fmt: skip
    t0 = time.perf_counter()
    args = {"method": "liboptv", "first": first, "last": last}
    stage = _open_stage(out, "liboptv", _fingerprint(exp_dir, args))
    done_dir = os.path.join(stage, "done")
    frames = range(first, last + 1)
    complete = set(os.listdir(done_dir)) if os.path.isdir(done_dir) else set()
    todo = [f for f in frames if str(f) not in complete]
    if frames_per_task is None:
        frames_per_task = min(50, max(1, math.ceil(len(todo) / (4 * _workers(client)))))
    # Runs of consecutive frames still to do, cut into tasks.
    tasks: list[tuple[int, int]] = []
    for f in todo:
        if tasks and tasks[-1][1] == f - 1 and f - tasks[-1][0] < frames_per_task:
            tasks[-1] = (tasks[-1][0], f)
        else:
            tasks.append((f, f))
    futures = [
        client.submit(_sequence_task, exp_dir, a, b, stage, key=f"openptv-seq-{a}-{b}-{uuid.uuid4().hex[:8]}",
                      retries=2)  # fmt: skip
        for a, b in tasks
    ]
    results = _gather(client, futures, len(tasks), 0, "sequence", t0, progress)
    t_seq = time.perf_counter() - t0
    t1 = time.perf_counter()
    fw, bw = _openptv.pipeline_track(exp_dir, first, last, stage, out)
    t_track = time.perf_counter() - t1
    if progress is not None:
        progress(len(tasks), len(tasks), {"stage": "track", "first": first, "last": last,
                                          "seconds": time.perf_counter() - t0})  # fmt: skip
    if not keep_stage:
        _close_stage(out)
    return {
        "method": "liboptv",
        "frames": (first, last),
        "tasks": len(tasks),
        "skipped": len(frames) - len(todo),
        "task_s": [r["task_s"] for r in results],
        "sequence_s": t_seq,
        "track_s": t_track,
        "forward_steps": fw,
        "backward_steps": bw,
        "seconds": time.perf_counter() - t0,
        "out": out,
    }


def _run_dense(client: Any, exp_dir: str, ncams: int, method: str, first: int, last: int,
               out: str, chunk: int | None, overlap: int, passes: int | None,
               tol_px: float, end_margin: int, progress: Progress | None,
               keep_stage: bool) -> dict[str, Any]:  # fmt: skip
    t0 = time.perf_counter()
    n = last - first + 1
    if method == "ipr":
        overlap = 0
    workers = _workers(client)
    if chunk is None:
        chunk = max(overlap + 1, math.ceil((n - overlap) / workers) + overlap)
    plan = plan_chunks(first, last, chunk, overlap)
    args = {"method": method, "first": first, "last": last, "plan": plan, "passes": passes}
    stage = _open_stage(out, method, _fingerprint(exp_dir, args))
    res = os.path.join(out, "res")
    overrides: dict[str, Any] = {} if passes is None else {"passes": passes}
    setup_path = os.path.join(stage, "setup.json")
    try:
        with open(setup_path) as f:
            setup = json.load(f)
    except (OSError, ValueError):
        fut = client.submit(_setup_task, exp_dir, method, first, last, res, overrides,
                            setup_path, key=f"openptv-setup-{uuid.uuid4().hex[:8]}", retries=2)  # fmt: skip
        setup = fut.result()
    t_setup = time.perf_counter() - t0
    if progress is not None:
        progress(0, len(plan), {"stage": "setup", "first": first, "last": last,
                                "seconds": t_setup})  # fmt: skip

    def chunk_file(a: int, b: int) -> str:
        return os.path.join(stage, f"chunk_{a}_{b}.json")

    def marker(a: int, b: int) -> str:
        return os.path.join(stage, f"done_{a}_{b}.json")

    complete = [p for p in plan if os.path.exists(marker(*p) if method == "ipr" else chunk_file(*p))]
    todo = [p for p in plan if p not in complete]
    futures = []
    for a, b in todo:
        target = res if method == "ipr" else chunk_file(a, b)
        mark = marker(a, b) if method == "ipr" else None
        futures.append(client.submit(
            _chunk_task, exp_dir, method, setup["config"], a, b, target, passes, mark,
            key=f"openptv-{method}-{a}-{b}-{uuid.uuid4().hex[:8]}", retries=2))  # fmt: skip
    results = _gather(client, futures, len(plan), len(complete), method, t0, progress)
    t_chunks = time.perf_counter() - t0 - t_setup
    summary: dict[str, Any] = {
        "method": method,
        "frames": (first, last),
        "chunks": plan,
        "tasks": len(todo),
        "skipped": len(complete),
        "task_s": [r["task_s"] for r in results],
        "setup_s": t_setup,
        "chunks_s": t_chunks,
        "search_px": setup["search_px"],
        "self_calibrated": setup["self_calibrated"],
    }
    if method == "stb":
        t1 = time.perf_counter()
        s = _openptv.dense_stitch(res, first, last, ncams, [chunk_file(a, b) for a, b in plan],
                                  tol_px * setup["mm_per_px"], end_margin)  # fmt: skip
        summary.update(tracks=s["tracks"], rows=s["rows"], cuts=s["cuts"],
                       stitch_s=time.perf_counter() - t1)  # fmt: skip
    if not keep_stage:
        _close_stage(out)
    summary["seconds"] = time.perf_counter() - t0
    summary["out"] = out
    return summary


def local_cluster(workers: int, threads: int | None = None, **kwargs: Any) -> Any:
    """A ``LocalCluster`` of ``workers`` worker processes, one task at a time each, each
    task's computation on ``threads`` threads (default: this machine's cores shared out;
    ``RAYON_NUM_THREADS`` of the worker processes)."""
    dd = _dask()
    if threads is None:
        threads = max(1, (os.cpu_count() or 1) // workers)
    env = {"RAYON_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1"}
    kwargs.setdefault("dashboard_address", None)
    return dd.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, env=env,
                           **kwargs)  # fmt: skip
