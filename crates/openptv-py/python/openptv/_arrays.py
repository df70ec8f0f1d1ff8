"""Input checks of the array functions, with optv's exception types and messages."""

from __future__ import annotations

from typing import Any

import numpy as np

_CNAMES = {"int64": "long", "int32": "int", "float32": "float", "uint8": "unsigned char"}


def float_array(a: Any, argname: str) -> np.ndarray:
    """``a`` must be a float64 ndarray (optv rejects lists with TypeError and other dtypes
    with ValueError, as Cython typed buffers do)."""
    if not isinstance(a, np.ndarray):
        raise TypeError(
            f"Argument '{argname}' has incorrect type (expected numpy.ndarray, "
            f"got {type(a).__name__})"
        )
    if a.dtype != np.float64:
        name = _CNAMES.get(a.dtype.name, a.dtype.name)
        raise ValueError(f"Buffer dtype mismatch, expected 'double' but got '{name}'")
    return a
