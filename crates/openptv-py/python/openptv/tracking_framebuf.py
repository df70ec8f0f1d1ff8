"""Targets (detected particle images) and target files, as ``optv.tracking_framebuf``.

Target positions are pixel coordinates (origin top-left, y down). ``_targets`` files are
read and written by the Rust core with liboptv's names and layout.
"""

from __future__ import annotations

from typing import Any, Iterator

from . import _openptv
from ._util import fspath

__all__ = ["CORRES_NONE", "PT_UNUSED", "Target", "TargetArray", "read_targets", "Frame"]

CORRES_NONE = -1
PT_UNUSED = -999


class Target:
    """One target: index ``pnr``, position ``x, y`` (pixels), pixel counts ``n, nx, ny``,
    grey sum ``sumg`` and ``tnr`` (row of the 3D particle using it, or -1).

    Either empty (all zero) or with all of pnr, tnr, x, y, n, nx, ny, sumg as keywords.
    """

    __slots__ = ("_pnr", "_x", "_y", "_n", "_nx", "_ny", "_sumg", "_tnr")

    def __init__(self, **kwargs: Any) -> None:
        self._pnr = self._n = self._nx = self._ny = self._sumg = self._tnr = 0
        self._x = self._y = 0.0
        if kwargs:
            self._pnr = int(kwargs["pnr"])
            self._tnr = int(kwargs["tnr"])
            self._x = float(kwargs["x"])
            self._y = float(kwargs["y"])
            self._n = int(kwargs["n"])
            self._nx = int(kwargs["nx"])
            self._ny = int(kwargs["ny"])
            self._sumg = int(kwargs["sumg"])

    @classmethod
    def _from_tuple(cls, t: tuple) -> "Target":
        o = cls.__new__(cls)
        o._pnr, o._x, o._y, o._n, o._nx, o._ny, o._sumg, o._tnr = t
        return o

    def _tuple(self) -> tuple[int, float, float, int, int, int, int, int]:
        return (self._pnr, self._x, self._y, self._n, self._nx, self._ny, self._sumg, self._tnr)

    def pnr(self) -> int:
        return self._pnr

    def set_pnr(self, pnr: int) -> None:
        self._pnr = int(pnr)

    def tnr(self) -> int:
        return self._tnr

    def set_tnr(self, tnr: int) -> None:
        self._tnr = int(tnr)

    def pos(self) -> tuple[float, float]:
        """Get target position - a tuple (x, y), pixels."""
        return (self._x, self._y)

    def set_pos(self, pos: Any) -> None:
        """Set target position in pixel coordinates (a 2-element sequence)."""
        self._x, self._y = float(pos[0]), float(pos[1])

    def count_pixels(self) -> tuple[int, int, int]:
        """Get the pixel counts (n, nx, ny): total, width, height."""
        return (self._n, self._nx, self._ny)

    def set_pixel_counts(self, n: int, nx: int, ny: int) -> None:
        """Set the pixel counts (total, width, height)."""
        self._n, self._nx, self._ny = int(n), int(nx), int(ny)

    def sum_grey_value(self) -> int:
        """Returns the sum of grey values of pixels belonging to target."""
        return self._sumg

    def set_sum_grey_value(self, sumg: int) -> None:
        self._sumg = int(sumg)

    def __repr__(self) -> str:
        return (
            f"Target(pnr={self._pnr}, tnr={self._tnr}, x={self._x}, y={self._y}, "
            f"n={self._n}, nx={self._nx}, ny={self._ny}, sumg={self._sumg})"
        )


def _qs_target_y(pix: list[Target], left: int, right: int) -> None:
    """liboptv's ``qs_target_y`` (Hoare partition, middle pivot), reproduced exactly so
    that ties end in the same order."""
    while True:
        i, j = left, right
        ym = pix[(left + right) // 2]._y
        while True:
            while pix[i]._y < ym and i < right:
                i += 1
            while ym < pix[j]._y and j > left:
                j -= 1
            if i <= j:
                pix[i], pix[j] = pix[j], pix[i]
                i += 1
                j -= 1
            if not i <= j:
                break
        if left < j:
            _qs_target_y(pix, left, j)
        if i < right:
            left = i  # tail call of qs_target_y(pix, i, right)
            continue
        return


class TargetArray:
    """An array of targets; indexing returns the stored Target itself (a view: changing it
    changes the array), as optv.

    Arguments:
    size - number of empty targets to allocate (0 for none).
    """

    __slots__ = ("_targets",)

    def __init__(self, size: int = 0) -> None:
        self._targets = [Target() for _ in range(max(int(size), 0))]

    @classmethod
    def _from_tuples(cls, tuples: list) -> "TargetArray":
        ta = cls()
        ta._targets = [Target._from_tuple(t) for t in tuples]
        return ta

    def _tuples(self) -> list[tuple]:
        return [t._tuple() for t in self._targets]

    def __len__(self) -> int:
        return len(self._targets)

    def __getitem__(self, ix: int) -> Target:
        ix = int(ix)
        if not 0 <= ix < len(self._targets):
            raise IndexError(f"target index {ix} out of range")
        return self._targets[ix]

    def __iter__(self) -> Iterator[Target]:
        return iter(list(self._targets))

    def sort_y(self) -> None:
        """Sorts the targets in-place by their Y coordinate (liboptv's quicksort, ties as
        liboptv) and renumbers ``pnr`` to the new order."""
        if len(self._targets) > 0:
            _qs_target_y(self._targets, 0, len(self._targets) - 1)
        for i, t in enumerate(self._targets):
            t._pnr = i

    def write(self, file_base: Any, frame_num: int) -> None:
        """Writes a _targets file: ``<file_base><frame>_targets`` (frame as %04d; frame 0:
        ``<file_base>_targets``). First line: number of targets; then per target
        pnr, x, y, n, nx, ny, sumg, tnr."""
        path = _openptv.targets_write_name(fspath(file_base), int(frame_num))
        _openptv.write_targets(path, self._tuples())


def read_targets(basename: Any, frame_num: int) -> TargetArray:
    """Reads a targets file and returns the targets within.

    Arguments:
    basename - Beginning of the file name, to which the frame number (%04d, none for
        frame <= 0) and ``_targets`` are added.
    frame_num - frame number.

    Raises ``openptv.errors.FileError`` / ``ParseError`` (OSError) for a missing or
    malformed file (optv returns an array whose ``len()`` raises).
    """
    path = _openptv.targets_read_name(fspath(basename), int(frame_num))
    return TargetArray._from_tuples(_openptv.read_targets(path))


class Frame:
    """A frame of particles: 3D positions (``rt_is``), and the targets per camera.

    Reads immediately when ``corres_file_base``, ``linkage_file_base``,
    ``target_file_base`` and ``frame_num`` are all given; else an empty frame.

    Arguments:
    num_cams - number of cameras.
    corres_file_base, linkage_file_base - base names of the correspondence (rt_is) and
        linkage (ptv_is) files, to which ``.<frame>`` is added.
    prio_file_base - base name of the prio (added) file (positions are not taken from it).
    target_file_base - one base name per camera for the ``_targets`` files.
    frame_num - the frame number.
    """

    def __init__(
        self,
        num_cams: int,
        corres_file_base: Any = None,
        linkage_file_base: Any = None,
        prio_file_base: Any = None,
        target_file_base: Any = None,
        frame_num: int | None = None,
    ) -> None:
        import numpy as np

        self._num_cams = int(num_cams)
        self._pos = np.empty((0, 3))
        self._corres = np.empty((0, self._num_cams), dtype=np.int32)
        self._targets: list[TargetArray] = [TargetArray() for _ in range(self._num_cams)]
        if frame_num is not None and None not in (
            corres_file_base,
            linkage_file_base,
            target_file_base,
        ):
            self.read(
                corres_file_base, linkage_file_base, target_file_base, frame_num, prio_file_base
            )

    def read(
        self,
        corres_file_base: Any,
        linkage_file_base: Any,
        target_file_base: Any,
        frame_num: int,
        prio_file_base: Any,
    ) -> bool:
        """Reads the frame's rt_is file (``<corres_file_base>.<frame>``) and the targets of
        each camera. The linkage and prio files hold no positions and are not needed for
        ``positions()`` / ``target_positions_for_camera()``. Returns True."""
        import numpy as np

        path = _openptv.result_name(fspath(corres_file_base), int(frame_num))
        pos, corres = _openptv.read_rt_is(path)
        self._pos = np.array(pos, dtype=np.float64).reshape(-1, 3)
        c = np.full((len(corres), self._num_cams), -1, dtype=np.int32)
        for i, p in enumerate(corres):
            k = min(len(p), self._num_cams)
            c[i, :k] = p[:k]
        self._corres = c
        self._targets = [read_targets(b, int(frame_num)) for b in target_file_base]
        return True

    def positions(self) -> Any:
        """Returns an (n,3) array for the 3D positions of the n particles in the frame."""
        return self._pos.copy()

    def target_positions_for_camera(self, cam: int) -> Any:
        """(n,2) pixel positions of each particle's target in camera ``cam`` (0-based),
        in the order of ``positions()``; NaN where the camera has no target."""
        import numpy as np

        out = np.full((len(self._pos), 2), np.nan)
        targs = self._targets[int(cam)]
        for i, t in enumerate(self._corres[:, int(cam)]):
            if t >= 0:
                out[i] = targs[int(t)].pos()
        return out
