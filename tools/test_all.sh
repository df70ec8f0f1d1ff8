#!/usr/bin/env bash
# Runs every test of the repository: formatting, lints, the Rust test suites.
# This is the README's test command and what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
# openptv-py is a Python extension: tested by tools/test_python.sh (pytest), not cargo.
cargo test --workspace --exclude openptv-py --release
# The Python package: builds the wheel, installs it next to optv 0.3.2 and runs the
# differential pytest suite.
./tools/test_python.sh
