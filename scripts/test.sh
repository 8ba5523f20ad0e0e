#!/usr/bin/env bash
# Install nanoauv with its test extras and run the whole test suite: lint gates, cargo test, stubtest, pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/nanoauv/target}"
PY="${PYTHON:-python3}"
echo "== installing nanoauv (release build of the Rust core)"
"$PY" -m pip install --quiet --disable-pip-version-check ".[test]"
echo "== lint gates (cargo fmt, clippy, ruff, mypy, room sizes)"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
"$PY" -m ruff check .
"$PY" -m mypy
"$PY" scripts/room_sizes.py --check --top 0
echo "== cargo test"
cargo test --workspace
echo "== stubtest"
"$PY" -m mypy.stubtest nanoauv._core --ignore-missing-stub
echo "== pytest"
"$PY" -m pytest -q tests
