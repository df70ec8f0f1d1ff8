#!/usr/bin/env bash
# Builds the Python package (crates/openptv-py, PyO3 + maturin) into a wheel, installs it in a
# virtual environment together with the real optv 0.3.2, and runs the differential pytest
# suite (crates/openptv-py/tests): every test calls openptv and optv with the same inputs,
# and PyPTV 0.4.3's batch runner runs on openptv (install_as_optv) and on optv.
#
#   tools/test_python.sh [pytest args...]
#
# Environment: PYTHON (interpreter >= 3.11, default python3), OPENPTV_PY_VENV (the venv,
# default target/venv-py; created from PyPI when missing), OPENPTV_PY_PROFILE (cargo
# profile of the build, default release). Exports OPENPTV_BIN (the `openptv` command built
# with the same profile) to the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=${OPENPTV_PY_VENV:-target/venv-py}
mkdir -p "$(dirname "$VENV")"
VENV="$(cd "$(dirname "$VENV")" && pwd)/$(basename "$VENV")"
PROFILE=${OPENPTV_PY_PROFILE:-release}

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet "maturin>=1.5,<2" pytest numpy "optv==0.3.2" mypy imageio
# PyPTV 0.4.3's batch runner and what it imports (tests/test_pyptv.py; its GUI deps are not needed).
"$VENV/bin/python" -m pip install --quiet scipy scikit-image traits pyyaml tqdm
"$VENV/bin/python" -m pip install --quiet --no-deps "pyptv==0.4.3"
# openptv.distributed's optional extra (openptv[dask]): tests/test_distributed.py.
"$VENV/bin/python" -m pip install --quiet "dask[distributed]"

# The `openptv` command: test_distributed.py compares with `openptv run` and makes its
# synthetic experiments with `openptv synth`.
cargo build --quiet --profile "$PROFILE" -p openptv-cli
TARGET_DIR=${CARGO_TARGET_DIR:-target}
if [ "$PROFILE" = dev ]; then PROFILE_DIR=debug; else PROFILE_DIR=$PROFILE; fi
export OPENPTV_BIN
OPENPTV_BIN="$(cd "$TARGET_DIR/$PROFILE_DIR" && pwd)/openptv"
# flowtracks 1.8.0 reads our HDF5 trajectories (tests/test_postprocess.py): its legacy HDF5
# reader needs PyTables; openptv.postprocess writes the file with h5py.
"$VENV/bin/python" -m pip install --quiet "flowtracks==1.8.0" tables h5py

rm -rf target/wheels/openptv-*.whl
"$VENV/bin/maturin" build --quiet --profile "$PROFILE" -m crates/openptv-py/Cargo.toml \
    --interpreter "$VENV/bin/python" --out target/wheels
"$VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps target/wheels/openptv-*.whl

# Run from the tests folder so that `import openptv` is the installed wheel, not the sources.
cd crates/openptv-py/tests
exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider "$@" .
