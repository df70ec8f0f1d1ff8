"""Post-processing of tracked trajectories: the core's ``openptv::postprocess`` (the same as
``openptv postprocess``, ``docs/postprocess.md``), returning numpy arrays, and a writer of
flowtracks' HDF5 trajectory format.

Filtering is a moving polynomial fit per point (Lüthi et al. 2005): positions (mm),
velocities (mm/frame, mm/s with ``frame_rate``) and accelerations from the same fit; the
window is chosen from the measured position noise unless given; outliers and limit
violations are flagged in the ``flags`` column, never dropped.

    import openptv
    t, noise, h = openptv.postprocess.table("exp/res", 10000, 10100, gradient_radius=5.0)
    df = openptv.postprocess.dataframe(t)          # pandas, when installed
    openptv.postprocess.save_flowtracks_hdf5("traj.h5", t, frame_rate=None)
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from . import _openptv
from ._dense import path

__all__ = [
    "COLUMNS",
    "FLAGS",
    "GRADIENT_COLUMNS",
    "dataframe",
    "save_flowtracks_hdf5",
    "table",
    "trajectories",
]

#: Columns of :func:`table` (and of ``openptv postprocess``'s CSV).
COLUMNS = ("trajectory", "frame", "x", "y", "z", "u", "v", "w", "ax", "ay", "az",
           "x_raw", "y_raw", "z_raw", "residual", "flags")
#: Columns added with ``gradient_radius``: ``du_i/dx_j`` row-major (1/frame, or 1/s),
#: divergence, relative divergence, vorticity, points in the fit (0: no tensor).
GRADIENT_COLUMNS = ("dudx", "dudy", "dudz", "dvdx", "dvdy", "dvdz", "dwdx", "dwdy", "dwdz",
                    "div", "rel_div", "wx", "wy", "wz", "gradient_points")
#: Bits of the ``flags`` column.
FLAGS = {"outlier": 1, "acc_limit": 2, "jerk_limit": 4, "bridged": 8, "reduced_order": 16}


def table(res_dir: Any, first: int, last: int, min_len: int = 2,
          frame_rate: Optional[float] = None, half_window: Optional[int] = None,
          max_half_window: int = 10, order: int = 3, noise: Optional[float] = None,
          outlier_sigmas: Optional[float] = 5.0, max_gap: int = 0, bridge_radius: float = 1.0,
          max_acc: Optional[float] = None, max_jerk: Optional[float] = None,
          gradient_radius: Optional[float] = None,
          gradient_min_points: int = 8) -> tuple[np.ndarray, float, int]:
    """Filtered trajectories of ``res_dir/ptv_is.first..last``: ``(table, noise_mm,
    half_window)``, the table (n, 16) with :data:`COLUMNS` (+ :data:`GRADIENT_COLUMNS`
    with ``gradient_radius``, mm), NaN where a value is not available. Limits in mm/frame²
    and mm/frame³. Errors: ``openptv.errors`` exceptions naming the file, ``ValueError``
    for bad options."""
    return _openptv.postprocess_table(
        path(res_dir), int(first), int(last), int(min_len),
        None if frame_rate is None else float(frame_rate),
        None if half_window is None else int(half_window), int(max_half_window), int(order),
        None if noise is None else float(noise),
        0.0 if outlier_sigmas is None else float(outlier_sigmas), int(max_gap),
        float(bridge_radius), None if max_acc is None else float(max_acc),
        None if max_jerk is None else float(max_jerk),
        None if gradient_radius is None else float(gradient_radius), int(gradient_min_points))


def _columns(t: np.ndarray) -> tuple[str, ...]:
    if t.shape[1] == len(COLUMNS):
        return COLUMNS
    if t.shape[1] == len(COLUMNS) + len(GRADIENT_COLUMNS):
        return COLUMNS + GRADIENT_COLUMNS
    raise ValueError(f"expected {len(COLUMNS)} or {len(COLUMNS) + len(GRADIENT_COLUMNS)} "
                     f"columns, got {t.shape[1]}")


def dataframe(t: np.ndarray) -> Any:
    """The :func:`table` as a pandas DataFrame (pandas must be installed), integer columns
    as integers."""
    import pandas as pd  # type: ignore[import-untyped,import-not-found,unused-ignore]

    df = pd.DataFrame(t, columns=list(_columns(t)))
    for c in ("trajectory", "frame", "flags", "gradient_points"):
        if c in df:
            df[c] = df[c].astype(np.int64)
    return df


def trajectories(t: np.ndarray) -> dict[int, np.ndarray]:
    """The rows of a :func:`table` (or ``openptv.trajectories.table``) by trajectory id,
    in frame order."""
    if len(t) == 0:
        return {}
    ids = t[:, 0].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(t)]
    return {int(ids[a]): t[a:b] for a, b in zip(starts, ends)}


def save_flowtracks_hdf5(filename: Any, t: np.ndarray) -> None:
    """Writes the trajectories of ``t`` (a :func:`table`, or ``openptv.trajectories.table``'s
    11 columns) in flowtracks' HDF5 format (``flowtracks.io.save_particles_table``; read by
    ``flowtracks.io.trajectories_table`` and ``flowtracks.scene.Scene``, which need
    PyTables): a table ``/particles`` with the fields ``trajid``, ``pos``, ``velocity``,
    ``accel`` (3-vectors) and ``time`` (the frame), plus ``flags`` for a filtered table, and
    a table ``/bounds`` (``trajid``, ``first``, ``last``). flowtracks works in metres:
    positions, velocities and accelerations are divided by 1000 (m, m/frame or m/s as the
    table's time unit). Written with h5py (must be installed), to a temporary name renamed
    over ``filename`` when complete."""
    import os

    import h5py  # type: ignore[import-untyped,import-not-found,unused-ignore]

    filename = os.fspath(filename)
    if t.ndim != 2 or t.shape[1] not in (11, len(COLUMNS), len(COLUMNS) + len(GRADIENT_COLUMNS)):
        raise ValueError(f"expected an (n, 11), (n, 16) or (n, 31) table, got {t.shape}")
    filtered = t.shape[1] != 11
    fields: list[tuple[Any, ...]] = [("trajid", np.int64), ("pos", np.float64, (3,)),
                                     ("velocity", np.float64, (3,)),
                                     ("accel", np.float64, (3,)), ("time", np.int64)]
    if filtered:
        fields.append(("flags", np.int64))
    rec = np.empty(len(t), dtype=np.dtype(fields))
    rec["trajid"] = t[:, 0].astype(np.int64)
    rec["time"] = t[:, 1].astype(np.int64)
    rec["pos"] = t[:, 2:5] / 1000.0
    rec["velocity"] = t[:, 5:8] / 1000.0
    rec["accel"] = t[:, 8:11] / 1000.0
    if filtered:
        rec["flags"] = t[:, 15].astype(np.int64)
    by_id = trajectories(t)
    bounds = np.array([(k, int(v[0, 1]), int(v[-1, 1])) for k, v in by_id.items()],
                      dtype=np.dtype([("trajid", np.int64), ("first", np.int64),
                                      ("last", np.int64)]))
    tmp = filename + ".tmp"
    with h5py.File(tmp, "w") as f:
        # PyTables reads compound datasets as tables; chunked so that they can grow.
        f.create_dataset("particles", data=rec, chunks=True, maxshape=(None,))
        f.create_dataset("bounds", data=bounds, chunks=True, maxshape=(None,))
    os.replace(tmp, filename)
