#!/usr/bin/env bash
# Every check of the project: formatting, lints, the Rust tests and the Python suite.
# Installs what it needs (the package with its test extras, ruff); real data is read from
# $SPATIALNAV_DATA, else ../shared/data beside the checkout; data tests skip without it, and
# once it is found, SPATIALNAV_REQUIRE_DATA=1 makes them fail instead of skipping.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${SPATIALNAV_DATA:-}" ] && [ -d ../shared/data ]; then
  SPATIALNAV_DATA="$(cd ../shared/data && pwd)"
  export SPATIALNAV_DATA
fi
# Found data must be used: a data test that skips then is a failure, not a pass.
if [ -n "${SPATIALNAV_DATA:-}" ] && [ -d "$SPATIALNAV_DATA" ] && [ -z "${SPATIALNAV_REQUIRE_DATA+set}" ]; then
  export SPATIALNAV_REQUIRE_DATA=1
  echo "== data: $SPATIALNAV_DATA (SPATIALNAV_REQUIRE_DATA=1: data tests fail instead of skipping)"
fi

echo "== install"
# The ray extra too: the suite checks that a sweep on a local Ray cluster gives the local tables.
python3 -m pip install --quiet --disable-pip-version-check ".[test,ray]" ruff

echo "== rust: fmt, clippy, tests"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
cargo test --quiet

echo "== python: ruff, pytest"
python3 -m ruff check py/python tests examples
python3 -m ruff format --check py/python tests examples
# The report tests open the HTML in headless Chromium; they skip without it. Installing it must
# never fail the run (no root, no network, another distribution): it is only announced.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  echo "== chromium (for the report tests)"
  # The package lists may be there already (then no update is needed) or stale.
  install_chromium() { DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; }
  { install_chromium || { DEBIAN_FRONTEND=noninteractive apt-get update -qq && install_chromium; }; } >/dev/null 2>&1 \
    || echo "== chromium: not installed (apt-get failed: no root or no network?); the report's browser tests skip"
fi
python3 -m pytest -q tests
