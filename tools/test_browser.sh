#!/usr/bin/env bash
# Real-browser test of `openptv gui`: headless Chromium (Debian's package) driven by
# playwright-core (tools/browser/, pinned by its package-lock.json). Installs what it needs:
# Chromium with apt-get when it is missing (as root; else it says what to install), the npm
# package with `npm ci`; builds the release `openptv`; runs tools/browser/gui_test.js, which
# starts `openptv gui data/test_cavity --port 0 --out TMP` and checks the page, the run and
# the refusals (no token, DNS rebinding, cross-site POST); then tools/browser/calib_test.js,
# which calibrates test_cavity's cameras through the Calibration workspace from default
# .ori files and compares the result with `openptv calibrate`'s. Called by tools/test_all.sh.
# Screenshots: ${CARGO_TARGET_DIR:-target}/gui-artifacts/*.png (calib-*.png: calibration).
# CHROMIUM=/path/to/chromium picks another browser; OPENPTV_SKIP_BROWSER=1 skips the test
# (saying so).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${OPENPTV_SKIP_BROWSER:-0}" = 1 ]; then
  echo "test_browser.sh: skipped (OPENPTV_SKIP_BROWSER=1)"
  exit 0
fi
if [ -n "${CHROMIUM:-}" ]; then
  browser="$CHROMIUM"
  if [ ! -x "$browser" ]; then
    echo "test_browser.sh: CHROMIUM=$browser is not an executable" >&2
    exit 1
  fi
else
  browser=/usr/bin/chromium
  if [ ! -x "$browser" ]; then
    if [ "$(id -u)" -ne 0 ]; then
      echo "test_browser.sh: $browser not found: apt-get install -y chromium (as root), or set CHROMIUM" >&2
      exit 1
    fi
    echo "test_browser.sh: installing Debian's chromium"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  fi
fi
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "test_browser.sh: needs node >= 20 and npm" >&2
  exit 1
fi
node_major="$(node -p 'process.versions.node.split(".")[0]')"
if [ "$node_major" -lt 20 ]; then
  echo "test_browser.sh: playwright-core needs node >= 20, found $(node --version)" >&2
  exit 1
fi
(cd tools/browser && npm ci --no-audit --no-fund --loglevel=error)
cargo build --release -p openptv-cli
target="${CARGO_TARGET_DIR:-target}"
CHROMIUM="$browser" timeout 600 node tools/browser/gui_test.js \
  "$target/release/openptv" "$target/gui-artifacts"
CHROMIUM="$browser" timeout 600 node tools/browser/calib_test.js \
  "$target/release/openptv" "$target/gui-artifacts"
