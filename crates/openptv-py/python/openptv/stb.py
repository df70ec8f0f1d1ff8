"""Shake-The-Box (STB): Lagrangian particle tracking of dense time-resolved image
sequences (Schanz et al. 2016) on top of IPR; the core's ``openptv::stb`` (the same as
``openptv stb``, see ``docs/stb.md``).

Positions are world mm, time in frames. Parameters are keyword arguments named as the
fields of the core's ``StbParams`` (``default_params()`` lists them); ``ipr`` and
``residual_ipr`` take dicts of IPR parameters (``openptv.ipr.default_params()``) that
override those defaults. An unknown name raises ``ValueError``.

    import openptv
    res = openptv.stb.run_experiment("my_experiment", 10000, 10029, out="my_experiment/stb")
    traj = res.trajectories()      # (m, 5): track, frame, x, y, z
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from . import _openptv
from ._dense import camera_setup, grey, path, saturation_of

__all__ = ["Track", "StbResult", "default_params", "run", "run_experiment"]


def default_params() -> dict[str, Any]:
    """STB's default parameters (the core's ``StbParams::default()``)."""
    return dict(_openptv.stb_default_params())


@dataclass
class Track:
    """A trajectory: ``start`` the frame index (0-based in the run) of its first point,
    ``positions`` (len, 3) world mm one per consecutive frame, ``intensity`` (len,)."""

    start: int
    positions: np.ndarray
    intensity: np.ndarray

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def end(self) -> int:
        """Frame index of the last point."""
        return self.start + len(self.positions) - 1


@dataclass
class StbResult:
    """The output tracks (at least ``min_len`` points, by start frame), the forward pass's
    per-frame statistics (``frames``: predicted, lost, new_particles, linked, started,
    tracked, full_ipr, shake_s, ipr_s, wall_s), those of each later pass of ``passes > 1``
    (``passes``: one list per pass, frames in the order the pass ran them), the shake-only
    backward pass's (``backward``) and the frame number of frame index 0 (``first``; 0 for
    the array entry point)."""

    tracks: list[Track]
    frames: list[dict[str, Any]] = field(default_factory=list)
    backward: list[dict[str, Any]] = field(default_factory=list)
    first: int = 0
    passes: list[list[dict[str, Any]]] = field(default_factory=list)

    @classmethod
    def _from(cls, d: dict[str, Any]) -> "StbResult":
        tracks = [Track(int(t["start"]), t["positions"], t["intensity"]) for t in d["tracks"]]
        return cls(tracks, list(d["frames"]), list(d["backward"]), int(d.get("first", 0)),
                   [list(p) for p in d.get("passes", [])])

    def positions(self, index: int) -> np.ndarray:
        """The (n, 3) positions of the tracks covering frame index ``index``, in track
        order (the rows of ``rt_is``)."""
        rows = [t.positions[index - t.start] for t in self.tracks if t.start <= index <= t.end]
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    def trajectories(self) -> np.ndarray:
        """All track points as an (m, 5) array of rows (track, frame, x, y, z): track =
        index in ``tracks``, frame = ``first`` + frame index (``trajectories.csv``)."""
        rows = [
            np.column_stack(
                (
                    np.full(len(t), i, dtype=np.float64),
                    self.first + t.start + np.arange(len(t), dtype=np.float64),
                    t.positions,
                )
            )
            for i, t in enumerate(self.tracks)
        ]
        return np.concatenate(rows) if rows else np.empty((0, 5))


def _prepare(params: dict[str, Any], sat: float | None) -> dict[str, Any]:
    params = dict(params)
    for key in ("ipr", "residual_ipr"):
        sub = dict(params.get(key) or {})
        if sat is not None:
            sub.setdefault("saturation", sat)
        if sub:
            params[key] = sub
        else:
            params.pop(key, None)
    return params


def run(
    frames: Sequence[Sequence[Any]],
    cals: Sequence[Any],
    control: Any,
    volume: Any,
    **params: Any,
) -> StbResult:
    """STB over a sequence held in memory.

    frames - per frame one (imy, imx) grey image per camera (any numeric dtype; uint8 /
    uint16 set the IPR ``saturation`` to 255 / 65535 unless given); cals, control, volume
    as for ``openptv.ipr.reconstruct``. ``params``: see ``default_params()``.
    """
    c, cp, vp = camera_setup(cals, control, volume)
    sat = saturation_of([img for f in frames for img in f])
    imgs = [grey(f) for f in frames]
    return StbResult._from(_openptv.stb_run(imgs, c, cp, vp, _prepare(params, sat)))


def run_experiment(
    exp_dir: Any,
    first: int | None = None,
    last: int | None = None,
    out: Any = None,
    **params: Any,
) -> StbResult:
    """``openptv stb EXP_DIR``: STB over the frames ``first..=last`` (default
    ``sequence.par``'s) of an experiment folder, writing the command's files into ``out``
    (default ``EXP_DIR/res``): ``rt_is.FRAME``, ``ptv_is.FRAME``, ``trajectories.csv``,
    ``stb_frames.csv``."""
    r = _openptv.stb_run_experiment(
        path(exp_dir), first, last, None if out is None else path(out), _prepare(params, None)
    )
    return StbResult._from(r)
