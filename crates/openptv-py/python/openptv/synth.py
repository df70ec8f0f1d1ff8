"""Synthetic sequences with ground truth, in memory (the core's ``openptv::synth``, as
``openptv synth`` writes them), and ``openptv score``'s matching of reconstructed points
to the truth. For tests and experiments with IPR and STB.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _openptv
from ._dense import camera_setup

__all__ = ["match", "sequence"]


def sequence(
    cals: Sequence[Any],
    control: Any,
    volume: Any,
    particles: int,
    frames: int,
    seed: int = 1,
    speed: float | None = None,
) -> tuple[list[list[np.ndarray]], list[np.ndarray]]:
    """``particles`` particles in the observation box of ``volume`` (as ``openptv synth``),
    carried by synth's divergence-free flow with the largest speed ``speed`` mm/frame
    (default 2 % of the box's largest extent) over ``frames`` frames, rendered in every
    camera (8-bit, synth's default appearance and noise, all from ``seed``).

    Returns (images, truth): images[t][cam] an (imy, imx) uint8 array; truth[t] the
    (particles, 3) true positions in mm, row i = particle i in every frame.
    """
    c, cp, vp = camera_setup(cals, control, volume)
    imgs, truth = _openptv.synth_sequence(
        c, cp, vp, int(particles), int(frames), int(seed), speed
    )
    return imgs, truth


def match(truth: Any, points: Any, tol_mm: float = 0.5) -> dict[str, Any]:
    """``openptv score``'s one-to-one matching (greedy by distance, within ``tol_mm``) of
    reconstructed ``points`` to ``truth`` (both (n, 3) mm). Returns a dict: matched,
    recall (matched / truth), ghost_fraction (unmatched / points), rms_mm (of the matched
    pairs) and truth_of_point (per point the truth row or -1)."""
    t = np.ascontiguousarray(truth, dtype=np.float64).reshape(-1, 3)
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    matched, rms, of_point = _openptv.match_points_arr(t, p, float(tol_mm))
    return {
        "matched": matched,
        "recall": matched / len(t) if len(t) else 0.0,
        "ghost_fraction": (len(p) - matched) / len(p) if len(p) else 0.0,
        "rms_mm": rms,
        "truth_of_point": np.array(of_point, dtype=np.int64),
    }
