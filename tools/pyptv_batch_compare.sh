#!/usr/bin/env bash
# PyPTV 0.4.3's batch runner on openptv instead of optv: runs `pyptv.pyptv_batch.main` on two
# copies of data/test_cavity (frames 10000-10004, parameters_Run1.yaml) - once with the real
# optv 0.3.2, once in a venv WITHOUT optv through `openptv.install_as_optv()` - and checks
# that both write the same files (every file under the two copies compared byte for byte).
#
#   tools/pyptv_batch_compare.sh [WORK_DIR]
#
# Environment: PYTHON (>= 3.11, default python3); OPTV_VENV (default target/venv-pyptv-optv)
# and OPENPTV_VENV (default target/venv-pyptv-openptv), created from PyPI when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
PYTHON=${PYTHON:-python3}
OPTV_VENV=${OPTV_VENV:-$ROOT/target/venv-pyptv-optv}
OPENPTV_VENV=${OPENPTV_VENV:-$ROOT/target/venv-pyptv-openptv}
WORK=${1:-$(mktemp -d)}
# What pyptv.pyptv_batch imports (pyptv itself without its GUI dependencies).
DEPS=(numpy scipy imageio scikit-image traits pyyaml tqdm)

for v in "$OPTV_VENV" "$OPENPTV_VENV"; do
    [ -x "$v/bin/python" ] || "$PYTHON" -m venv "$v"
    "$v/bin/python" -m pip install --quiet "${DEPS[@]}"
    "$v/bin/python" -m pip install --quiet --no-deps "pyptv==0.4.3"
done
"$OPTV_VENV/bin/python" -m pip install --quiet "optv==0.3.2"
if "$OPENPTV_VENV/bin/python" -c "import optv" 2>/dev/null; then
    echo "error: $OPENPTV_VENV must not have optv installed" >&2
    exit 1
fi
"$OPENPTV_VENV/bin/python" -m pip install --quiet "maturin>=1.5,<2"
rm -rf target/wheels-pyptv
"$OPENPTV_VENV/bin/maturin" build --quiet --release -m crates/openptv-py/Cargo.toml \
    --interpreter "$OPENPTV_VENV/bin/python" --out target/wheels-pyptv
"$OPENPTV_VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps target/wheels-pyptv/openptv-*.whl

for lib in optv openptv; do
    rm -rf "$WORK/$lib"
    mkdir -p "$WORK/$lib"
    cp -r data/test_cavity/. "$WORK/$lib/"
    rm -rf "$WORK/$lib/reference_liboptv"
done
run='import sys; from pyptv.pyptv_batch import main; main(sys.argv[1], 10000, 10004)'
"$OPTV_VENV/bin/python" -c "$run" "$WORK/optv/parameters_Run1.yaml" > "$WORK/optv.log"
"$OPENPTV_VENV/bin/python" -c "import openptv; openptv.install_as_optv(); $run" \
    "$WORK/openptv/parameters_Run1.yaml" > "$WORK/openptv.log"

echo "optv:    $(grep 'Total processing time' "$WORK/optv.log")"
echo "openptv: $(grep 'Total processing time' "$WORK/openptv.log")"
"$PYTHON" - "$WORK" <<'PY'
import sys
from pathlib import Path
work = Path(sys.argv[1])
a, b = work / "optv", work / "openptv"
files = lambda r: {str(p.relative_to(r)) for p in r.rglob("*") if p.is_file()}
fa, fb = files(a), files(b)
new = sorted(f for f in fa if f.startswith("res/") or f.endswith("_targets"))
diff = sorted(f for f in fa & fb if (a / f).read_bytes() != (b / f).read_bytes())
only = sorted(fa ^ fb)
print(f"optv wrote {len(new)} result/target files; differing: {len(diff)}; in one run only: {len(only)}")
for f in diff[:20] + only[:20]:
    print("  ", f)
sys.exit(1 if diff or only or not new else 0)
PY
