#!/usr/bin/env bash
# IPR benchmark at increasing particle density in test_cavity's 4 cameras.
#
# 1. The in-memory benchmark (crates/openptv/examples/bench_ipr.rs): per target density
#    (particles per pixel, counted in the illuminated region: N / the mean over cameras of
#    the area of the convex hull of the projected observation box), one synth frame is
#    generated, IPR reconstructs it, and it is scored as `openptv score` does. Prints recall,
#    ghost fraction, position RMS and the wall and CPU seconds of IPR per frame.
# 2. With LIBOPTV=1 (default) and the same particle counts: `openptv synth` writes a
#    one-frame experiment, liboptv 0.3.2 (tools/liboptv_reference.py) runs detection +
#    correspondences on it, `openptv ipr` runs on the same folder, and `openptv score`
#    scores both. Prints a second table (liboptv next to ours).
#
#    liboptv's results are kept in WORK_DIR and reused by a later run with the same
#    WORK_DIR (they do not depend on the IPR parameters).
#
# usage: tools/bench_ipr.sh [WORK_DIR]
# env:   PPP (default "0.001 0.004 0.01 0.05"), SEED (default 1), LIBOPTV (1|0, default 1),
#        PY (python with optv 0.3.2, default /work/venv-optv/bin/python), REPEATS (default 1)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${1:-$(mktemp -d -t bench_ipr.XXXXXX)}
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd)
PPP=${PPP:-"0.001 0.004 0.01 0.05"}
SEED=${SEED:-1}
LIBOPTV=${LIBOPTV:-1}
PY=${PY:-/work/venv-optv/bin/python}
export SEED REPEATS=${REPEATS:-1}

cargo build --release -q -p openptv --example bench_ipr
cargo build --release -q -p openptv-cli
BIN=$ROOT/target/release/openptv

echo "== in-memory IPR benchmark (machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))"
# shellcheck disable=SC2086
"$ROOT/target/release/examples/bench_ipr" data/test_cavity $PPP | tee "$WORK/inmemory.txt"
[ "$LIBOPTV" = 1 ] || exit 0

now() { date +%s.%N; }
ROWS=$WORK/rows.tsv
: > "$ROWS"
# the particle counts of the in-memory table (column 2 of its data rows)
for n in $(awk 'NR > 2 {print $2}' "$WORK/inmemory.txt"); do
    exp=$WORK/synth_$n
    if [ -f "$WORK/liboptv_$n.wall" ] && [ -f "$WORK/score_liboptv_$n.json" ]; then
        echo "== $n particles: reusing synth + liboptv results in $WORK" >&2
    else
        rm -rf "$exp" "$WORK/liboptv_$n"
        echo "== $n particles: synth, liboptv" >&2
        "$BIN" synth "$exp" --particles "$n" --frames 1 --seed "$SEED" --cameras data/test_cavity >&2
        t0=$(now)
        "$PY" tools/liboptv_reference.py "$exp" "$WORK/liboptv_$n" > "$WORK/liboptv_$n.log"
        t1=$(now)
        echo "$t1 - $t0" | bc > "$WORK/liboptv_$n.wall"
        "$BIN" score "$exp" --results "$WORK/liboptv_$n/sequence" \
            --json "$WORK/score_liboptv_$n.json" > /dev/null
    fi
    printf '%s\tliboptv sequence\t%s\t%s\n' "$n" "$WORK/score_liboptv_$n.json" \
        "$(cat "$WORK/liboptv_$n.wall")" >> "$ROWS"
    echo "== $n particles: openptv ipr" >&2
    rm -rf "$WORK/ipr_$n"
    t0=$(now)
    "$BIN" ipr "$exp" --out "$WORK/ipr_$n" > "$WORK/ipr_$n.log"
    t1=$(now)
    "$BIN" score "$exp" --results "$WORK/ipr_$n" --json "$WORK/score_ipr_$n.json" > /dev/null
    printf '%s\topenptv ipr\t%s\t%s\n' "$n" "$WORK/score_ipr_$n.json" \
        "$(echo "$t1 - $t0" | bc)" >> "$ROWS"
done
echo
echo "== one synth frame per count, seed $SEED, scored by openptv score (work dir $WORK)"
python3 - "$ROWS" <<'PY'
import json, sys
print(f"{'particles':>9} {'method':<17} {'points':>7} {'recall':>7} {'ghosts':>7} {'RMS mm':>7} {'wall s':>7}")
for line in open(sys.argv[1]):
    n, name, score, wall = line.rstrip("\n").split("\t")
    s = json.load(open(score))["scores"]
    print(f"{n:>9} {name:<17} {s['points']:>7} {s['recall']:>7.3f} {s['ghost_fraction']:>7.3f} "
          f"{s['rms_mm']:>7.3f} {float(wall):>7.1f}")
PY
echo "wall s: the whole liboptv_reference.py run (detection + correspondences + tracking stages) or openptv ipr (image reading + IPR)"
