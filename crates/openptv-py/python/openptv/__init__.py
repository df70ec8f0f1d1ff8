"""openptv: 3D particle tracking velocimetry (openptv-rs), with an optv 0.3.2-compatible API.

The modules ``calibration``, ``parameters``, ``tracking_framebuf``, ``transforms``,
``imgcoord``, ``epipolar``, ``orientation``, ``image_processing``, ``segmentation``, ``correspondences`` and ``tracker`` mirror
optv's; ``install_as_optv()`` registers
them as ``optv.*`` so code written for optv runs unchanged. ``openptv.Experiment`` is the
Pythonic entry point: open an experiment folder and get numpy arrays back. Beyond optv:
``ipr`` (per-frame iterative particle reconstruction), ``stb`` (Shake-The-Box tracking) and
``synth`` (synthetic sequences with ground truth).
"""

from __future__ import annotations

import sys
import types

from . import _openptv, _util
from . import calibration, correspondences, epipolar, errors, image_processing, imgcoord, orientation
from . import parameters, segmentation, tracker, tracking_framebuf, transforms
from . import ipr, postprocess, stb, synth, trajectories
from .experiment import Experiment

__version__: str = _openptv.__version__

__all__ = [
    "Experiment",
    "calibration",
    "correspondences",
    "epipolar",
    "errors",
    "image_processing",
    "imgcoord",
    "install_as_optv",
    "ipr",
    "orientation",
    "parameters",
    "postprocess",
    "segmentation",
    "stb",
    "synth",
    "tracker",
    "tracking_framebuf",
    "trajectories",
    "transforms",
]

#: optv modules provided by this build.
OPTV_MODULES = (
    "calibration",
    "parameters",
    "tracking_framebuf",
    "transforms",
    "imgcoord",
    "epipolar",
    "orientation",
    "image_processing",
    "segmentation",
    "correspondences",
    "tracker",
)


for _name in OPTV_MODULES:
    _util.check_typed_args(getattr(sys.modules[__name__], _name))


def install_as_optv(force: bool = False) -> types.ModuleType:
    """Registers openptv's optv-compatible modules as ``optv`` and ``optv.<module>`` in
    ``sys.modules``, so ``import optv.calibration`` etc. use openptv.

    A real ``optv`` already imported is replaced only with ``force=True`` (else
    RuntimeError). Returns the ``optv`` package object. All of optv's modules are provided.
    """
    existing = sys.modules.get("optv")
    if existing is not None and not getattr(existing, "__openptv__", False) and not force:
        raise RuntimeError("a real optv is already imported; pass force=True to replace it")
    pkg = types.ModuleType("optv", "openptv's optv-compatible modules (see openptv)")
    pkg.__path__ = []  # a package: submodules resolve through sys.modules
    setattr(pkg, "__version__", "0.3.2")
    setattr(pkg, "__openptv__", True)
    sys.modules["optv"] = pkg
    for name in OPTV_MODULES:
        mod = getattr(sys.modules[__name__], name)
        sys.modules[f"optv.{name}"] = mod
        setattr(pkg, name, mod)
    return pkg
