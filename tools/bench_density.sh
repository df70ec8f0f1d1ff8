#!/usr/bin/env bash
# Scores against ground truth at increasing particle density, in test_cavity's cameras:
# for each particle count, `openptv synth` writes a synthetic experiment (FRAMES frames),
# liboptv runs on it (tools/liboptv_reference.py: correspondences in sequence/, tracking in
# forward/), and `openptv score` scores both stages; when the `openptv run` subcommand
# exists, our own pipeline runs on the same folder (`openptv run EXP --out OURS`) and is
# scored too. Prints one table; the JSON scores stay in WORK_DIR.
#
# usage: tools/bench_density.sh [WORK_DIR]
# env:   PY (python with optv 0.3.2, default /work/venv-optv/bin/python),
#        COUNTS (default "1500 5000 15000"), FRAMES (default 3), SEED (default 1),
#        CAMERAS (default data/test_cavity), RIG (ring4 or plane3: generated cameras instead)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${1:-$(mktemp -d -t bench_density.XXXXXX)}
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd)
PY=${PY:-/work/venv-optv/bin/python}
COUNTS=${COUNTS:-"1500 5000 15000"}
FRAMES=${FRAMES:-3}
SEED=${SEED:-1}
CAMERAS=${CAMERAS:-data/test_cavity}
RIG=${RIG:-}
if [ -n "$RIG" ]; then SOURCE=(--rig "$RIG"); CAMERAS="generated rig $RIG"; else SOURCE=(--cameras "$CAMERAS"); fi

cargo build --release -q -p openptv-cli
BIN=$ROOT/target/release/openptv
HAVE_RUN=0
if "$BIN" run --help 2>/dev/null | grep -q -- "--out"; then HAVE_RUN=1; fi
HAVE_SEQ=0
if "$BIN" sequence --help 2>/dev/null | grep -q -- "--out"; then HAVE_SEQ=1; fi
NO_LIMITS=0
if "$BIN" sequence --help 2>/dev/null | grep -q -- "--no-limits"; then NO_LIMITS=1; fi

now() { date +%s.%N; }
# The folder holding our rt_is/ptv_is files: $1 itself, or its forward/, res/ or sequence/.
results_dir() {
    for d in "$1" "$1/forward" "$1/res" "$1/sequence"; do
        if compgen -G "$d/rt_is.*" > /dev/null; then echo "$d"; return; fi
    done
    echo "$1"
}

ROWS=$WORK/rows.tsv
: > "$ROWS"
for n in $COUNTS; do
    exp=$WORK/synth_$n
    rm -rf "$exp" "$WORK/liboptv_$n" "$WORK/ours_$n"
    echo "== $n particles: synth" >&2
    "$BIN" synth "$exp" --particles "$n" --frames "$FRAMES" --seed "$SEED" "${SOURCE[@]}" >&2
    echo "== $n particles: liboptv" >&2
    t0=$(now)
    "$PY" tools/liboptv_reference.py "$exp" "$WORK/liboptv_$n" > "$WORK/liboptv_$n.log"
    t1=$(now)
    for stage in sequence forward; do
        "$BIN" score "$exp" --results "$WORK/liboptv_$n/$stage" \
            --json "$WORK/score_liboptv_${stage}_$n.json" > /dev/null
        printf '%s\tliboptv %s\t%s\t%s\t%s\n' "$n" "$stage" "$WORK/score_liboptv_${stage}_$n.json" \
            "$(echo "$t1 - $t0" | bc)" "$WORK/liboptv_$n/timings.json" >> "$ROWS"
    done
    # Our correspondence stage alone (`openptv sequence`), with liboptv's limits and
    # without them.
    if [ "$HAVE_SEQ" = 1 ]; then
        variants=("sequence")
        [ "$NO_LIMITS" = 1 ] && variants+=("sequence --no-limits")
        for v in "${variants[@]}"; do
            tag=${v// /_}
            echo "== $n particles: openptv $v" >&2
            rm -rf "$WORK/ours_${tag}_$n"
            t0=$(now)
            # shellcheck disable=SC2086
            "$BIN" $v "$exp" --out "$WORK/ours_${tag}_$n" --quiet > "$WORK/ours_${tag}_$n.log" 2>&1
            t1=$(now)
            "$BIN" score "$exp" --results "$(results_dir "$WORK/ours_${tag}_$n")" \
                --json "$WORK/score_ours_${tag}_$n.json" > /dev/null
            printf '%s\topenptv %s\t%s\t%s\t-\n' "$n" "$v" "$WORK/score_ours_${tag}_$n.json" \
                "$(echo "$t1 - $t0" | bc)" >> "$ROWS"
        done
    fi
    if [ "$HAVE_RUN" = 1 ]; then
        echo "== $n particles: openptv run" >&2
        t0=$(now)
        "$BIN" run "$exp" --out "$WORK/ours_$n" > "$WORK/ours_$n.log" 2>&1
        t1=$(now)
        "$BIN" score "$exp" --results "$(results_dir "$WORK/ours_$n")" \
            --json "$WORK/score_ours_$n.json" > /dev/null
        printf '%s\topenptv run\t%s\t%s\t-\n' "$n" "$WORK/score_ours_$n.json" \
            "$(echo "$t1 - $t0" | bc)" >> "$ROWS"
    fi
done

echo
echo "synthetic experiments, cameras: $CAMERAS, $FRAMES frames, seed $SEED (work dir $WORK)"
python3 - "$ROWS" <<'PY'
import json, sys
print(f"{'particles':>9} {'pipeline':<28} {'targets/cam':>11} {'points/fr':>9} {'recall':>7} "
      f"{'ghosts':>7} {'RMS mm':>7} {'link P':>7} {'link R':>7} {'wall s':>7}")
for line in open(sys.argv[1]):
    n, name, score, wall, timings = line.rstrip("\n").split("\t")
    s = json.load(open(score))["scores"]
    tg = "-"
    if timings != "-":
        pf = json.load(open(timings))["per_frame"]
        tg = f"{sum(sum(f['targets']) / len(f['targets']) for f in pf) / len(pf):.0f}"
    l = s.get("links")
    lp = f"{l['precision']:.3f}" if l else "-"
    lr = f"{l['recall']:.3f}" if l else "-"
    print(f"{n:>9} {name:<28} {tg:>11} {s['points'] / s['frames']:>9.0f} {s['recall']:>7.3f} "
          f"{s['ghost_fraction']:>7.3f} {s['rms_mm']:>7.3f} {lp:>7} {lr:>7} {float(wall):>7.1f}")
PY
echo "matching tolerance $(python3 -c "import json;print(json.load(open('$(head -1 "$ROWS" | cut -f3)'))['scores']['tolerance_mm'])") mm; wall s: the whole liboptv_reference.py run (all stages), or the openptv command"
