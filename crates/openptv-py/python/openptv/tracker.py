"""Particle tracking over a sequence's result files, as ``optv.tracker``.

``Tracker`` runs the core's tracking step (liboptv's 4-frame tracker, forward and backward)
on the files the sequence step wrote: ``res/rt_is.N`` and the cameras' ``_targets``; it
writes ``rt_is.N``, ``ptv_is.N``, ``added.N`` (or the names of ``naming``) and rewrites the
``_targets`` as liboptv.
"""

from __future__ import annotations

from typing import Any, Sequence

from . import _openptv
from ._util import fspath
from .calibration import Calibration
from .parameters import ControlParams, SequenceParams, TrackingParams, VolumeParams

__all__ = ["Tracker", "default_naming"]

default_naming = {"corres": b"res/rt_is", "linkage": b"res/ptv_is", "prio": b"res/added"}

#: The naming keys in the core's order: particles (rt_is), links (ptv_is), priorities (added).
_KEYS = ("corres", "linkage", "prio")


class Tracker:
    """Workflow: ``restart()``, ``step_forward()`` while it returns True, ``finalize()``;
    or ``full_forward()``; then optionally ``full_backward()``.

    Arguments:
    cpar, vpar, tpar, spar - the usual parameter objects; ``spar``'s image base names are
        the base names of the ``_targets`` files, its frame range the frames tracked.
    cals - a list of Calibration objects.
    naming - {'corres', 'linkage', 'prio'} base names of the result files (str or bytes,
        any names, as optv): frame N's files are ``<base>.N``; missing keys take
        ``default_naming``.
    flatten_tol - tolerance (mm) of the distortion correction of created particles.

    Differences from optv: the frames are tracked when ``finalize()`` runs (the whole run
    at once, with the same files as result), so ``step_forward()`` only advances the step
    counter; ``vpar`` is not modified; the 3D-only tracker (``*_3d``) is not available.
    """

    def __init__(
        self,
        cpar: ControlParams,
        vpar: VolumeParams,
        tpar: TrackingParams,
        spar: SequenceParams,
        cals: Sequence[Calibration],
        naming: dict[str, Any] | None = None,
        flatten_tol: float = 0.0001,
    ) -> None:
        names = dict(default_naming)
        names.update(naming or {})
        self._names = [fspath(names[key]) for key in _KEYS]
        self._cpar, self._vpar, self._tpar, self._spar = cpar, vpar, tpar, spar
        self._cals = list(cals)
        self._flatten_tol = float(flatten_tol)
        self._step = spar.get_first()
        self._pending = False

    def _run(self, backward: bool) -> None:
        n = len(self._cals)
        _openptv.run_track_files(
            self._cpar._values(),
            self._vpar._values(),
            self._tpar._values(),
            [c._values() for c in self._cals],
            self._spar.get_first(),
            self._spar.get_last(),
            backward,
            self._names,
            [self._spar.get_img_base_name(cam) for cam in range(n)],
            self._flatten_tol,
        )

    def restart(self) -> None:
        """Prepare a tracking run (the step counter goes to the first frame)."""
        self._step = self._spar.get_first()
        self._pending = True

    def step_forward(self) -> bool:
        """Advance one frame; False when the last frame is reached. The tracking itself
        runs in ``finalize()``."""
        if self._step >= self._spar.get_last():
            return False
        self._step += 1
        self._pending = True
        return True

    def finalize(self) -> None:
        """Finish a tracking run: tracks the sequence forward and writes the results."""
        if self._pending:
            self._run(backward=False)
            self._pending = False

    def full_forward(self) -> None:
        """Do a full tracking run from restart to finalize."""
        self.restart()
        while self.step_forward():
            pass
        self.finalize()

    def full_backward(self) -> None:
        """Does a full backward run on existing (forward) tracking results."""
        self._run(backward=True)

    def current_step(self) -> int:
        return self._step

    def step_forward_3d(self) -> bool:
        """Not available in openptv (raises NotImplementedError)."""
        raise NotImplementedError("the 3D-only tracker (track3d_loop) is not in openptv")

    def full_forward_3d(self) -> None:
        """Not available in openptv (raises NotImplementedError)."""
        raise NotImplementedError("the 3D-only tracker (track3d_loop) is not in openptv")
