"""Small helpers shared by the optv-compatible modules."""

from __future__ import annotations

import os
from typing import Any

import numpy as np


def fspath(p: Any) -> str:
    """A path given as str, bytes or os.PathLike, as str (bytes decoded as UTF-8)."""
    p = os.fspath(p)
    if isinstance(p, bytes):
        return p.decode("utf-8")
    return p


def vector(values: Any, n: int, message: str) -> np.ndarray:
    """``values`` as a float64 array of exactly ``n`` elements, else ValueError(message)."""
    try:
        a = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ValueError(message) from e
    if a.shape != (n,):
        raise ValueError(message)
    return a


def result_array(res: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """optv's ``out=`` convention: copy ``res`` into ``out`` when given and return it."""
    if out is None:
        return res
    out[...] = res
    return out
