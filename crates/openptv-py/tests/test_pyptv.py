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
