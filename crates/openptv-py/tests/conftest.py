"""Shared fixtures of the differential suite: every test runs the same calls through
openptv and through the real optv 0.3.2 (installed in the test venv) and compares.

Reference values therefore come from optv 0.3.2 itself, computed at test time.
Data: ``data/test_cavity`` and ``data/liboptv_fodder`` of the repository.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
CAVITY = REPO / "data" / "test_cavity"
FODDER = REPO / "data" / "liboptv_fodder"
SPLITTER = REPO / "data" / "pyptv_test_splitter"

optv = pytest.importorskip("optv", reason="the differential suite needs optv==0.3.2")
assert optv.__version__ == "0.3.2", optv.__version__


def all_ori_files() -> list[Path]:
    """Every .ori of the bundled data (test_cavity and the liboptv fodder)."""
    files = sorted(glob.glob(str(CAVITY / "cal" / "*.ori")))
    files += sorted(glob.glob(str(FODDER / "**" / "*.ori"), recursive=True))
    return [Path(f) for f in files]


def addpar_for(ori: Path) -> Path | None:
    """The .addpar beside an .ori (same base), if any."""
    cand = Path(str(ori)[: -len(".ori")] + ".addpar")
    return cand if cand.exists() else None


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240806)


@pytest.fixture
def chdir_tmp(tmp_path: Path):
    old = os.getcwd()
    os.chdir(tmp_path)
    yield tmp_path
    os.chdir(old)
