"""A sweep over optv 0.3.2's public functions, classes and methods: called with no
arguments, with a wrong-typed object for every required argument, and with a wrong-shaped
array for every required argument, openptv's ``install_as_optv()`` layer must end as optv
does: succeed where optv succeeds, raise the exception type optv raises (openptv's own
errors subclass the builtin types), raise something where optv crashes the interpreter.

optv's outcomes are measured at test time, in a child interpreter that is restarted after
a crash (optv 0.3.2 aborts on some wrong arguments, e.g. ``Calibration.from_file(obj, obj)``
with a double free); openptv's in this process. The signatures and defaults themselves are
compared by test_api.py. Differences that are known and deliberate are listed in
``KNOWN``, with the reason; the test fails on any other difference and on a listed one
that has gone.
"""

from __future__ import annotations

import builtins
import importlib
import inspect
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import openptv

MODULES = list(openptv.OPTV_MODULES)

#: How the sweep makes an instance of each class whose methods it calls.
INSTANCES = {
    "calibration.Calibration": "cls()",
    "parameters.ControlParams": "cls(4)",
    "parameters.MultimediaParams": "cls()",
    "parameters.SequenceParams": "cls(num_cams=4)",
    "parameters.TargetParams": "cls()",
    "parameters.TrackingParams": "cls()",
    "parameters.VolumeParams": "cls()",
    "tracking_framebuf.TargetArray": "cls(3)",
    "tracking_framebuf.Target": "cls()",
}

#: Known differences: call -> (openptv's outcome, why). Empty when the layers agree.
KNOWN: dict[str, tuple[str, str]] = {
    # optv's set_affine_trans indexes its argument without a type check (AttributeError
    # from its body); openptv says the argument has the wrong type.
    "calibration.Calibration.set_affine_trans|wrong": ("TypeError", "optv: AttributeError"),
    # optv stores each element into a C int (TypeError for an array element); openptv
    # converts the sequence at once (ValueError for a 2-D array).
    "parameters.TargetParams.set_grey_thresholds|shape": ("ValueError", "optv: TypeError"),
}

# The child (and this process) run the same sweep code: it lists the calls and runs one.
SWEEP = textwrap.dedent(
    """
    import importlib, inspect
    import numpy as np

    MODULES = %r
    INSTANCES = %r
    WRONG = object()

    def signature(f):
        try:
            return inspect.signature(f)
        except (TypeError, ValueError):
            return None

    def calls():
        out = []
        for m in MODULES:
            mod = importlib.import_module("optv." + m)
            for n in sorted(dir(mod)):
                o = getattr(mod, n)
                if n.startswith("_") or getattr(o, "__module__", None) != "optv." + m:
                    continue
                if inspect.isclass(o):
                    out += [f"{m}.{n}|none", f"{m}.{n}|wrong1"]
                elif callable(o) and signature(o) is not None:
                    out += [f"{m}.{n}|none", f"{m}.{n}|wrong", f"{m}.{n}|shape"]
        for key in INSTANCES:
            m, n = key.split(".")
            cls = getattr(importlib.import_module("optv." + m), n)
            for meth in sorted(dir(cls)):
                if meth.startswith("_"):
                    continue
                sig = signature(getattr(cls, meth))
                if sig is None:
                    continue
                req = [p for p in sig.parameters.values()
                       if p.name != "self" and p.default is inspect.Parameter.empty]
                if req:
                    out += [f"{key}.{meth}|none", f"{key}.{meth}|wrong", f"{key}.{meth}|shape"]
        return out

    def run(call):
        name, how = call.split("|")
        parts = name.split(".")
        mod = importlib.import_module("optv." + parts[0])
        obj = getattr(mod, parts[1])
        if len(parts) == 3:
            obj = getattr(eval(INSTANCES[parts[0] + "." + parts[1]], {"cls": obj}), parts[2])
        if how == "wrong1":
            args = (WRONG,)
        elif how == "none":
            args = ()
        else:
            sig = inspect.signature(obj)
            req = [p for p in sig.parameters.values()
                   if p.name != "self" and p.default is inspect.Parameter.empty]
            arg = WRONG if how == "wrong" else np.zeros((2, 7))
            args = (arg,) * len(req)
        try:
            obj(*args)
            return "ok"
        except Exception as e:
            return type(e).__name__
    """
) % (MODULES, INSTANCES)

CHILD = SWEEP + textwrap.dedent(
    """
    import json, sys
    for call in json.loads(sys.argv[1]):
        print("start " + call, flush=True)
        print("end " + json.dumps([call, run(call)]), flush=True)
    """
)


def optv_outcomes(calls: list[str], cwd) -> dict[str, str]:
    """optv's outcome of every call, in child interpreters ("crash" where one died)."""
    out: dict[str, str] = {}
    todo = list(calls)
    while todo:
        res = subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(todo)],
            capture_output=True, text=True, cwd=cwd,
        )  # fmt: skip
        started = None
        for line in res.stdout.splitlines():
            if line.startswith("start "):
                started = line[6:]
            elif line.startswith("end "):
                call, outcome = json.loads(line[4:])
                out[call] = outcome
                started = None
        if res.returncode == 0:
            break
        assert started is not None, res.stderr[-2000:]
        out[started] = "crash"
        todo = todo[todo.index(started) + 1 :]
    return out


def same(optv_outcome: str, ours: str) -> bool:
    if optv_outcome == "crash":
        return ours != "ok"
    if optv_outcome == ours:
        return True
    base = getattr(builtins, optv_outcome, None)
    ours_cls = getattr(builtins, ours, None) or getattr(openptv.errors, ours, None)
    return (
        isinstance(base, type)
        and isinstance(ours_cls, type)
        and issubclass(ours_cls, base)
    )


def test_wrong_arguments_end_as_in_optv(tmp_path, monkeypatch):
    # Some setters write files when given names: everything happens in tmp_path.
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(SWEEP, scope)  # noqa: S102 - the sweep's own code, above
    calls = scope["calls"]()
    assert len(calls) > 250
    ref = optv_outcomes(calls, tmp_path)
    assert sorted(ref) == sorted(calls)
    saved = {k: v for k, v in sys.modules.items() if k == "optv" or k.startswith("optv.")}
    try:
        for k in saved:
            del sys.modules[k]
        openptv.install_as_optv()
        ours = {call: scope["run"](call) for call in calls}
    finally:
        for k in [k for k in sys.modules if k == "optv" or k.startswith("optv.")]:
            del sys.modules[k]
        sys.modules.update(saved)
    differing = {
        call: (ref[call], ours[call]) for call in calls if not same(ref[call], ours[call])
    }
    unexplained = {c: d for c, d in differing.items() if c not in KNOWN or KNOWN[c][0] != d[1]}
    gone = sorted(c for c in KNOWN if c not in differing)
    assert unexplained == {}, "\n".join(
        f"{c}: optv {a}, openptv {b}" for c, (a, b) in sorted(unexplained.items())
    )
    assert gone == [], f"listed as known differences but now equal: {gone}"
    crashes = sorted(c for c in calls if ref[c] == "crash")
    print(f"{len(calls)} calls, optv crashed on {len(crashes)}: {crashes}")
