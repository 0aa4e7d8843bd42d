#!/usr/bin/env bash
# Every check of the project: formatting, lints, the Rust tests and the Python suite.
# Installs what it needs (the package with its test extras, ruff); real data is read from
# $SPATIALNAV_DATA, else ../shared/data beside the checkout, and data tests skip without it.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${SPATIALNAV_DATA:-}" ] && [ -d ../shared/data ]; then
  SPATIALNAV_DATA="$(cd ../shared/data && pwd)"
  export SPATIALNAV_DATA
fi

echo "== install"
python3 -m pip install --quiet --disable-pip-version-check ".[test]" ruff

echo "== rust: fmt, clippy, tests"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
cargo test --quiet

echo "== python: ruff, pytest"
python3 -m ruff check py/python tests examples
python3 -m ruff format --check py/python tests examples
python3 -m pytest -q tests
