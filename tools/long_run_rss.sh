#!/usr/bin/env bash
# Peak memory of a long `openptv run` (docs/reliability.md, "Long runs"): a synthetic
# experiment (`openptv synth --rig plane3`: 3 cameras, 256 x 256 px, few particles) of
# each frame count given, run with `openptv run --progress json`; prints frames, wall
# time, peak RSS (GNU time's maximum resident set size) and the last progress line.
#
# usage: tools/long_run_rss.sh [FRAMES...]   (default: 1000 10000)
#   PARTICLES=20 (particles per frame), WORK=DIR (default: a temporary folder, removed),
#   OPENPTV=path/to/openptv (default: target/release/openptv, built if missing)
# Disk: ~200 kB per frame (3 TIFFs of 64 kB + results): 2 GB for 10,000 frames.
set -euo pipefail
cd "$(dirname "$0")/.."
frames=("${@:-1000 10000}")
[ $# -eq 0 ] && frames=(1000 10000)
particles="${PARTICLES:-20}"
target="${CARGO_TARGET_DIR:-target}"
bin="${OPENPTV:-$target/release/openptv}"
[ -x "$bin" ] || nice -n 19 cargo build --release -p openptv-cli
work="${WORK:-$(mktemp -d)}"
[ -z "${WORK:-}" ] && trap 'rm -rf "$work"' EXIT
printf '%8s %10s %10s %14s  %s\n' frames synth_s run_s peak_rss_kib "last progress line"
for n in "${frames[@]}"; do
    exp="$work/synth$n"
    rm -rf "$exp"
    t0=$(date +%s.%N)
    nice -n 19 "$bin" --quiet synth "$exp" --rig plane3 --particles "$particles" --frames "$n" >/dev/null
    t1=$(date +%s.%N)
    nice -n 19 /usr/bin/time -f '%M' -o "$work/rss$n" "$bin" --progress json run "$exp" \
        >"$work/run$n.out" 2>"$work/progress$n.jsonl"
    t2=$(date +%s.%N)
    last=$(grep '^{' "$work/progress$n.jsonl" | tail -1)
    printf '%8d %10.1f %10.1f %14d  %s\n' "$n" "$(echo "$t1 - $t0" | bc)" \
        "$(echo "$t2 - $t1" | bc)" "$(tail -1 "$work/rss$n")" "$last"
    rm -rf "$exp"
done
