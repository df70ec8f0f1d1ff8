"""Trajectories from the tracker's links (``res/ptv_is.FRAME``): the core's
``openptv::trajectories``, the same as ``openptv export`` (``docs/cli.md``, "export").

Positions are world mm; velocities mm/frame and accelerations mm/frame² (mm/s and mm/s²
with ``frame_rate``), by central differences inside a trajectory and one-sided at its
ends. Ids and points are flowtracks' (``flowtracks.io.trajectories_ptvis``), which works in
metres and uses forward differences instead.

    import openptv
    for t in openptv.trajectories.load("exp/res", 10000, 10004, min_len=3):
        print(t.trajid, t.frames[0], t.pos.shape)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _openptv
from ._dense import path

__all__ = ["COLUMNS", "Trajectory", "load", "table"]

#: Columns of :func:`table` (and of ``openptv export``'s CSV).
COLUMNS = ("trajectory", "frame", "x", "y", "z", "u", "v", "w", "ax", "ay", "az")


@dataclass
class Trajectory:
    """One particle through consecutive frames: ``frames`` (n,) int, ``pos``, ``vel``,
    ``acc`` (n, 3)."""

    trajid: int
    frames: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray

    def __len__(self) -> int:
        return len(self.frames)


def table(res_dir: Any, first: int, last: int, min_len: int = 2,
          frame_rate: Optional[float] = None) -> np.ndarray:
    """Every point of every trajectory of ``res_dir/ptv_is.first..last`` with at least
    ``min_len`` points: an (n, 11) array with the columns :data:`COLUMNS`, trajectories in
    id order, points in frame order. Missing or inconsistent files raise
    ``openptv.errors`` exceptions naming the file."""
    return _openptv.trajectories_table(path(res_dir), int(first), int(last), int(min_len),
                                       None if frame_rate is None else float(frame_rate))


def load(res_dir: Any, first: int, last: int, min_len: int = 2,
         frame_rate: Optional[float] = None) -> list[Trajectory]:
    """The trajectories of :func:`table`, one :class:`Trajectory` each, in id order."""
    t = table(res_dir, first, last, min_len, frame_rate)
    if len(t) == 0:
        return []
    ids = t[:, 0].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(t)]
    return [Trajectory(int(ids[a]), t[a:b, 1].astype(np.int64), t[a:b, 2:5].copy(),
                       t[a:b, 5:8].copy(), t[a:b, 8:11].copy()) for a, b in zip(starts, ends)]
