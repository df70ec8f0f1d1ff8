#!/usr/bin/env bash
# Runs every test of the repository: formatting, lints, the Rust test suites, the GUI in a
# browser, the Python package.
# This is the README's test command and what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
# openptv-py is a Python extension: tested by tools/test_python.sh (pytest), not cargo.
cargo test --workspace --exclude openptv-py --release
# The GUI in a real browser: headless Debian Chromium (apt-get install when missing, as root)
# driven by playwright-core (npm ci): page, run, refusals of requests without the token.
./tools/test_browser.sh
# The Python package: builds the wheel, installs it next to optv 0.3.2 and runs the
# differential pytest suite.
./tools/test_python.sh
