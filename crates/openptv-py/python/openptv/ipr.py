"""Iterative Particle Reconstruction (IPR): per-frame 3D reconstruction of dense particle
images (Wieneke 2013) on liboptv's camera model; the core's ``openptv::ipr`` (the same as
``openptv ipr``, see ``docs/ipr.md``).

Positions are world mm, image quantities pixels and grey values. Parameters are keyword
arguments named as the fields of the core's ``IprParams`` (``default_params()`` lists them
with their defaults); an unknown name raises ``ValueError``.

    import openptv
    exp = openptv.Experiment("my_experiment")
    images = [exp.read_image(cam, 10000) for cam in range(exp.num_cams)]
    rec = openptv.ipr.reconstruct(images, exp.cals, exp.control, exp.volume, sigma_px=1.2)
    rec.positions          # (n, 3) mm
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from . import _openptv
from ._dense import camera_setup, grey, path, saturation_of

__all__ = ["Reconstruction", "default_params", "reconstruct", "run_experiment"]


def default_params() -> dict[str, Any]:
    """IPR's default parameters (the core's ``IprParams::default()``)."""
    return dict(_openptv.ipr_default_params())


@dataclass
class Reconstruction:
    """The particles of one frame.

    positions - (n, 3) world mm; pixels - (n, cams, 2) projections, pixels;
    amplitudes - (n, cams) peak grey values above the background (0: not seen);
    intensity - (n,) the intensity used for ghost removal; width - (n,) image width
    relative to the model's sigma; loops - per outer loop a dict (cameras, tol_px, peaks,
    candidates, particles).
    """

    positions: np.ndarray
    pixels: np.ndarray
    amplitudes: np.ndarray
    intensity: np.ndarray
    width: np.ndarray
    loops: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def _from(cls, d: dict[str, Any]) -> "Reconstruction":
        return cls(
            positions=d["positions"],
            pixels=d["pixels"],
            amplitudes=d["amplitudes"],
            intensity=d["intensity"],
            width=d["width"],
            loops=list(d["loops"]),
        )

    def __len__(self) -> int:
        return len(self.positions)


def reconstruct(
    images: Sequence[Any],
    cals: Sequence[Any],
    control: Any,
    volume: Any,
    **params: Any,
) -> Reconstruction:
    """IPR of one frame.

    images - one (imy, imx) grey image per camera (any numeric dtype; uint8 / uint16 set
    ``saturation`` to 255 / 65535 unless given); cals - the cameras' ``Calibration``s;
    control - ``ControlParams`` (image size, pixel pitch, media); volume - ``VolumeParams``
    (the observation volume). ``params``: see ``default_params()``.
    """
    c, cp, vp = camera_setup(cals, control, volume)
    sat = saturation_of(images)
    if sat is not None:
        params.setdefault("saturation", sat)
    return Reconstruction._from(_openptv.ipr_reconstruct(grey(images), c, cp, vp, params))


def run_experiment(
    exp_dir: Any,
    first: int | None = None,
    last: int | None = None,
    out: Any = None,
    **params: Any,
) -> dict[int, Reconstruction]:
    """``openptv ipr EXP_DIR``: IPR on every frame ``first..=last`` (default
    ``sequence.par``'s) of an experiment folder, writing ``out/rt_is.FRAME`` (default
    ``EXP_DIR/res``) as the command does. Returns {frame: Reconstruction}."""
    r = _openptv.ipr_run_experiment(
        path(exp_dir), first, last, None if out is None else path(out), params
    )
    return {int(f): Reconstruction._from(d) for f, d in r.items()}
