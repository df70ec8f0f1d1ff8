"""The public surface: every name of optv's modules exists in openptv with the same
parameter names and defaults; the typed stubs match the runtime (mypy's stubtest);
install_as_optv lets optv code run on openptv."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
import textwrap

import pytest

import openptv

MODULES = list(openptv.OPTV_MODULES)
#: optv names openptv deliberately leaves out: numpy aliases and Cython module attributes.
IGNORED = {"np", "numpy", "DTYPE", "ITYPE"}


def public(obj):
    return {n for n in vars(obj) if not n.startswith("_") and n not in IGNORED}


def params(f):
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        return None  # Cython without signature info
    return [(p.name, p.default) for p in sig.parameters.values() if p.name != "self"]


@pytest.mark.parametrize("name", MODULES)
def test_module_surface_matches_optv(name):
    r = importlib.import_module(f"optv.{name}")
    o = importlib.import_module(f"openptv.{name}")
    own = {n for n in public(r)  # defined in the optv module itself (not imports like Union)
           if getattr(getattr(r, n), "__module__", f"optv.{name}") == f"optv.{name}"}  # fmt: skip
    missing = sorted(n for n in own if not hasattr(o, n))
    assert missing == [], f"openptv.{name} lacks {missing}"
    for n in own:
        ro, oo = getattr(r, n), getattr(o, n)
        if inspect.isclass(ro) and ro.__module__ == f"optv.{name}":
            lacking = sorted(m for m in public(ro) if not hasattr(oo, m))
            assert lacking == [], f"{name}.{n} lacks {lacking}"
            for m in public(ro):
                rp, op = params(getattr(ro, m)), params(getattr(oo, m))
                if rp is not None:
                    assert op == rp, f"{name}.{n}.{m}: {op} != {rp}"
        elif callable(ro) and not inspect.isclass(ro):
            rp, op = params(ro), params(oo)
            if rp is not None:
                assert op == rp, f"{name}.{n}: {op} != {rp}"


def test_stubs_match_runtime():
    stubtest = pytest.importorskip("mypy.stubtest")
    assert stubtest
    res = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "openptv"], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_install_as_optv_runs_optv_code_on_openptv(tmp_path):
    """In a fresh interpreter where the real optv is hidden, optv-style code imports
    openptv's modules."""
    from conftest import CAVITY

    code = textwrap.dedent(
        f"""
        import sys
        class Block:  # hide the real optv
            def find_spec(self, name, path=None, target=None):
                if name == "optv" or name.startswith("optv."):
                    raise ImportError("real optv hidden")
        sys.meta_path.insert(0, Block())
        import openptv
        openptv.install_as_optv()
        from optv.calibration import Calibration
        from optv.parameters import ControlParams
        from optv.imgcoord import image_coordinates
        from optv.transforms import convert_arr_metric_to_pixel
        import optv, numpy as np
        assert optv.__version__ == "0.3.2"
        assert Calibration.__module__ == "openptv.calibration"
        cal = Calibration()
        cal.from_file(b"{CAVITY}/cal/cam1.tif.ori", b"{CAVITY}/cal/cam1.tif.addpar")
        cpar = ControlParams(4)
        cpar.read_control_par(b"{CAVITY}/parameters/ptv.par")
        pix = convert_arr_metric_to_pixel(
            image_coordinates(np.zeros((1, 3)), cal, cpar.get_multimedia_params()), cpar)
        print(repr(pix[0, 0]), repr(pix[0, 1]))
        from optv.tracker import Tracker
        print(Tracker.__module__)
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    # the same projection through the real optv
    import numpy as np
    import optv.calibration
    import optv.imgcoord
    import optv.parameters
    import optv.transforms

    cal = optv.calibration.Calibration()
    cal.from_file(f"{CAVITY}/cal/cam1.tif.ori".encode(), f"{CAVITY}/cal/cam1.tif.addpar".encode())
    cpar = optv.parameters.ControlParams(4)
    cpar.read_control_par(f"{CAVITY}/parameters/ptv.par")
    pix = optv.transforms.convert_arr_metric_to_pixel(
        optv.imgcoord.image_coordinates(np.zeros((1, 3)), cal, cpar.get_multimedia_params()), cpar
    )
    lines = res.stdout.splitlines()
    assert lines[0] == f"{pix[0, 0]!r} {pix[0, 1]!r}"
    assert lines[1] == "openptv.tracker"


def test_install_as_optv_refuses_to_replace_a_real_optv():
    import optv  # the real one, imported by conftest

    with pytest.raises(RuntimeError, match="real optv"):
        openptv.install_as_optv()
    assert sys.modules["optv"] is optv
