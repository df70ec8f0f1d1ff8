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
    """``values`` as a float64 array of exactly ``n`` elements, else ValueError(message);
    TypeError (as optv's typed array arguments) for an object that is not numeric at all."""
    try:
        a = np.asarray(values, dtype=np.float64).reshape(-1)
    except TypeError as e:
        raise TypeError(f"{message} (got {type(values).__name__})") from e
    except ValueError as e:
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


#: optv's extension types: a function argument declared with one of them (``ControlParams
#: cparam`` in optv's Cython) is type-checked on entry, before anything else.
_TYPED = (
    "Calibration",
    "ControlParams",
    "MultimediaParams",
    "SequenceParams",
    "TargetParams",
    "TrackingParams",
    "VolumeParams",
    "TargetArray",
    "Target",
    "Frame",
    "MatchedCoords",
)


def check_typed_args(module: Any) -> None:
    """Wraps every public function of ``module`` that has arguments annotated with one of
    optv's extension types so that a wrong-typed value there (None passes, as in Cython)
    raises optv's TypeError on entry, as Cython's argument check does, before the function
    looks at its other arguments (its shape checks would raise ValueError first)."""
    import functools
    import inspect
    import typing

    for name in getattr(module, "__all__", ()):
        fn = getattr(module, name)
        if not inspect.isfunction(fn):
            continue
        try:
            hints = typing.get_type_hints(fn)
        except Exception:  # noqa: BLE001 - annotations that do not resolve: no checks
            continue
        params = list(inspect.signature(fn).parameters)
        checks = [
            (i, p, hints[p])
            for i, p in enumerate(params)
            if isinstance(hints.get(p), type) and hints[p].__name__ in _TYPED
        ]
        if not checks:
            continue

        def wrapper(*args: Any, __fn: Any = fn, __checks: Any = checks, **kw: Any) -> Any:
            for i, p, cls in __checks:
                v = args[i] if i < len(args) else kw.get(p)
                if v is not None and not isinstance(v, cls):
                    raise TypeError(
                        f"Argument '{p}' has incorrect type (expected "
                        f"optv.{cls.__module__.rsplit('.', 1)[-1]}.{cls.__name__}, "
                        f"got {type(v).__name__})"
                    )
            return __fn(*args, **kw)

        setattr(module, name, functools.wraps(fn)(wrapper))
