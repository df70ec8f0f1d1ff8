#!/usr/bin/env bash
# Geometry speed against optv 0.3.2, measured in one run on the same machine and inputs:
# criterion's median (crates/openptv/benches/geometry.rs) and the median of
# tools/bench_geometry_optv.py (BENCH_REPEATS runs, default 20). Prints optv / Rust.
#
#   tools/bench_geometry.sh [python-with-optv]     (default /work/venv-optv/bin/python)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-${OPTV_PYTHON:-/work/venv-optv/bin/python}}
TARGET=${CARGO_TARGET_DIR:-target}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
LOG=$(mktemp)
cargo bench -p openptv --bench geometry -- --noplot >"$LOG" 2>&1 || { cat "$LOG"; exit 1; }
OPTV_JSON=$("$PY" tools/bench_geometry_optv.py 2>/dev/null | tail -1)

"$PY" - "$TARGET" "$OPTV_JSON" <<'PYEOF'
import json, sys
target, optv = sys.argv[1], json.loads(sys.argv[2])
n = optv["n"]
print(f"{'operation':20} {'Rust median':>14} {'optv median':>14} {'optv/Rust':>10}   ({n} points)")
for op in ("project_4cams", "triangulate_4cams"):
    with open(f"{target}/criterion/geometry/{op}/new/estimates.json") as f:
        rust = json.load(f)["median"]["point_estimate"] * 1e-9
    print(f"{op:20} {rust * 1e3:11.3f} ms {optv[op] * 1e3:11.3f} ms {optv[op] / rust:9.2f}x")
PYEOF
