"""Builders that create the same objects in openptv and optv from one description."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import openptv.calibration as ocal
import openptv.parameters as opar
import optv.calibration as rcal
import optv.parameters as rpar

from conftest import CAVITY, addpar_for


def cal_pair(ori: Path):
    """(openptv Calibration, optv Calibration) read from ``ori`` and its .addpar."""
    add = addpar_for(ori)
    o = ocal.Calibration()
    r = rcal.Calibration()
    o.from_file(str(ori), None if add is None else str(add))
    if add is None:
        r.from_file(str(ori).encode())
    else:
        r.from_file(str(ori).encode(), str(add).encode())
    return o, r


def cavity_cals():
    """The 4 test_cavity cameras as (openptv list, optv list)."""
    pairs = [cal_pair(CAVITY / "cal" / f"cam{i}.tif.ori") for i in range(1, 5)]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def cavity_control():
    """test_cavity's ptv.par in both libraries."""
    o = opar.ControlParams(4)
    r = rpar.ControlParams(4)
    o.read_control_par(str(CAVITY / "parameters" / "ptv.par"))
    r.read_control_par(str(CAVITY / "parameters" / "ptv.par"))
    return o, r


def cavity_volume():
    o = opar.VolumeParams()
    r = rpar.VolumeParams()
    o.read_volume_par(str(CAVITY / "parameters" / "criteria.par"))
    r.read_volume_par(str(CAVITY / "parameters" / "criteria.par"))
    return o, r


def volume_points(rng: np.random.Generator, n: int) -> np.ndarray:
    """n world points (mm) inside test_cavity's observation volume (criteria.par:
    x -40..40, z -20..25; y like x)."""
    return np.column_stack(
        [rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), rng.uniform(-20, 25, n)]
    )
