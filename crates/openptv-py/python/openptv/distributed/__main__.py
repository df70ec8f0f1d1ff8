"""``python -m openptv.distributed run EXP_DIR --first F --last L [--method liboptv|stb|ipr]
[--out DIR] (--local N | --scheduler ADDRESS)``: ``openptv run`` on a Dask cluster (a
``LocalCluster`` of N worker processes, or the scheduler at ADDRESS, e.g. one started by
dask-jobqueue), with a line per finished task on stderr."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import local_cluster, run


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m openptv.distributed",
                                description="openptv run on a Dask cluster")  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run an experiment's frame range on a Dask cluster")
    r.add_argument("exp_dir", help="experiment folder (on storage all workers see)")
    r.add_argument("--first", type=int, help="first frame (default: sequence.par's)")
    r.add_argument("--last", type=int, help="last frame (default: sequence.par's)")
    r.add_argument("--method", choices=["liboptv", "stb", "ipr"], default="liboptv")
    r.add_argument("--out", help="output folder (default: the experiment folder)")
    where = r.add_mutually_exclusive_group(required=True)
    where.add_argument("--local", type=int, metavar="N", help="start a LocalCluster of N workers")
    where.add_argument("--scheduler", metavar="ADDRESS", help="connect to a Dask scheduler")
    r.add_argument("--threads", type=int,
                   help="--local: threads per worker (default: the cores shared out)")  # fmt: skip
    r.add_argument("--frames-per-task", type=int, help="liboptv: frames per task")
    r.add_argument("--chunk", type=int, help="stb/ipr: frames per chunk (default: one per worker)")
    r.add_argument("--overlap", type=int, default=8, help="stb: frames shared by chunks (8)")
    r.add_argument("--passes", type=int, help="stb: tracking passes (default 3)")
    r.add_argument("--keep-stage", action="store_true", help="keep the staging folder")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: list[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    import distributed

    cluster = None
    if a.local is not None:
        if a.local < 1:
            print("--local needs at least 1 worker", file=sys.stderr)
            return 2
        cluster = local_cluster(a.local, a.threads)
        client = distributed.Client(cluster)
    else:
        client = distributed.Client(a.scheduler)

    def progress(done: int, total: int, info: dict[str, Any]) -> None:
        if not a.quiet:
            print(f"{info['stage']}: {done}/{total} done (frames {info['first']}-{info['last']}), "
                  f"{info['seconds']:.1f} s", file=sys.stderr, flush=True)  # fmt: skip

    try:
        s = run(a.exp_dir, a.first, a.last, client=client, method=a.method, out=a.out,
                frames_per_task=a.frames_per_task, chunk=a.chunk, overlap=a.overlap,
                passes=a.passes, progress=progress, keep_stage=a.keep_stage)  # fmt: skip
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if not a.quiet:
        f0, f1 = s["frames"]
        print(f"frames {f0}..{f1}, {s['method']}: {s['tasks']} tasks run, {s['skipped']} "
              f"complete from an earlier run, results under {s['out']}")  # fmt: skip
        if s["method"] == "stb":
            print(f"tracks: {s['tracks']}; cuts (frame, alive before, alive after, joined): "
                  f"{s['cuts']}")  # fmt: skip
        print(f"total (wall): {s['seconds']:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
