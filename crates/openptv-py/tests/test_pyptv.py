"""PyPTV 0.4.3's batch runner (sequence + forward tracking of test_cavity frames
10000-10004) writes the same files with openptv, installed as optv in an interpreter where
the real optv cannot be imported, as with the real optv.

Needs pyptv 0.4.3 (``pip install --no-deps pyptv==0.4.3`` plus numpy, scipy, imageio,
scikit-image, traits, pyyaml, tqdm); skipped otherwise. tools/pyptv_batch_compare.sh does
the same with two separate virtual environments (one without optv at all).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap

import pytest

from conftest import CAVITY

pytest.importorskip("pyptv.pyptv_batch", reason="needs pyptv==0.4.3 and its batch dependencies")

BLOCK_OPTV = textwrap.dedent(
    """
    import sys
    class _Block:
        def find_spec(self, name, path=None, target=None):
            if name == "optv" or name.startswith("optv."):
                raise ImportError("real optv hidden")
    sys.meta_path.insert(0, _Block())
    import openptv
    openptv.install_as_optv()
    """
)
RUN = "import sys; from pyptv.pyptv_batch import main; main(sys.argv[1], 10000, 10004)"


def files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_pyptv_batch_writes_the_same_files(tmp_path):
    for lib in ("optv", "openptv"):
        shutil.copytree(CAVITY, tmp_path / lib, ignore=shutil.ignore_patterns("reference_liboptv"))
    for lib, prefix in (("optv", ""), ("openptv", BLOCK_OPTV)):
        res = subprocess.run(
            [sys.executable, "-c", prefix + RUN, str(tmp_path / lib / "parameters_Run1.yaml")],
            capture_output=True,
            text=True,
        )
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
        assert "Batch processing completed successfully" in res.stdout
    a, b = files(tmp_path / "optv"), files(tmp_path / "openptv")
    written = [f for f in a if f.startswith("res/") or f.endswith("_targets")]
    assert len(written) == 35  # rt_is, ptv_is, added x 5 frames + 4 cameras x 5 _targets
    assert sorted(a) == sorted(b)
    different = sorted(f for f in a if a[f] != b[f])
    assert different == []


SPLITTER_RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from pyptv.pyptv_batch_plugins import run_batch
    run_batch(Path(sys.argv[1]).resolve(), 1000001, 1000005,
              tracking_plugin="ext_tracker_splitter", sequence_plugin="ext_sequence_splitter")
    """
)


def reference_files(root):
    """The outputs of PyPTV's splitter plugins on optv 0.3.2 (tools/gen_splitter_fixtures.py)."""
    ref = root / "reference_pyptv"
    return {
        str(p.relative_to(ref)): p.read_bytes()
        for sub in ("img", "res")
        for p in (ref / sub).iterdir()
    }


def test_pyptv_splitter_plugins_on_openptv_write_what_they_write_on_optv(tmp_path):
    """PyPTV 0.4.3's own splitter plugins (image_split + optv calls) run on openptv."""
    from conftest import SPLITTER

    work = tmp_path / "exp"
    shutil.copytree(SPLITTER, work, ignore=shutil.ignore_patterns("reference_pyptv"))
    res = subprocess.run(
        [sys.executable, "-c", BLOCK_OPTV + SPLITTER_RUN, str(work / "parameters_Run1.yaml")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "Batch processing completed successfully" in res.stdout, res.stdout[-3000:]
    want = reference_files(SPLITTER)
    assert len(want) == 35
    got = {f: (work / f).read_bytes() for f in want if (work / f).exists()}
    assert sorted(got) == sorted(want)
    assert sorted(f for f in want if got[f] != want[f]) == []


def test_experiment_with_splitter_equals_pyptv_splitter_plugins(tmp_path):
    """openptv.Experiment(..., splitter=True): sequence + forward tracking as the plugins."""
    from conftest import SPLITTER
    from openptv import Experiment

    work = tmp_path / "exp"
    shutil.copytree(SPLITTER, work, ignore=shutil.ignore_patterns("reference_pyptv"))
    (work / "res").mkdir()
    exp = Experiment(work, splitter=True)
    assert exp.image_path(3, 1000002) == str(work / "img/C001H001S0001000002.tif")
    assert [exp.short_base(c) for c in range(4)] == [f"img/cam{k}." for k in range(1, 5)]
    assert exp.read_image(2, 1000001).shape == (512, 512)
    exp.sequence()
    exp.track()
    want = reference_files(SPLITTER)
    different = sorted(f for f in want if (work / f).read_bytes() != want[f])
    assert different == []
