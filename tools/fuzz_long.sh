#!/usr/bin/env bash
# Long form of the reader fuzz tests (crates/openptv/tests/fuzz_readers.rs and
# crates/openptv-gui/tests/fuzz_query.rs; see docs/reliability.md, "Fuzzed readers"):
# N inputs per reader (default 1,000,000) from the committed corpus, a fresh RNG seed
# unless OPENPTV_FUZZ_SEED is set. OPENPTV_FUZZ_SECONDS=S stops each reader after S
# seconds (the summary says so and gives the real count). Prints one line per reader:
# inputs, accepted (parsed without error), slowest input, peak heap, peak / bound.
#
# usage: tools/fuzz_long.sh [N]      (THREADS=2: readers run in parallel)
# A failing input is saved under target/tmp/fuzz-crashes/ (path printed); the run stops.
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENPTV_FUZZ_INPUTS="${1:-1000000}"
export OPENPTV_FUZZ_SEED="${OPENPTV_FUZZ_SEED:-$(date +%s)}"
threads="${THREADS:-2}"
target="${CARGO_TARGET_DIR:-target}"
log="$target/fuzz_long.log"
mkdir -p "$target"
echo "fuzz_long: $OPENPTV_FUZZ_INPUTS inputs per reader, seed $OPENPTV_FUZZ_SEED, $threads threads" | tee "$log"
start=$(date +%s)
status=0
nice -n 19 cargo test --release -p openptv --test fuzz_readers -- --nocapture \
    --test-threads "$threads" 2>&1 | tee -a "$log" || status=1
nice -n 19 cargo test --release -p openptv-gui --test fuzz_query -- --nocapture 2>&1 \
    | tee -a "$log" || status=1
echo
echo "fuzz_long: summary ($(($(date +%s) - start)) s; log $log)"
grep '^fuzz: ' "$log" | sort
exit $status
