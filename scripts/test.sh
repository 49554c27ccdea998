#!/usr/bin/env bash
# The whole test suite, with every set-up step it needs on a fresh machine.
# Numerical tests run in release mode (the integrator tests simulate tens of seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --release --locked 2>&1 | tee "$log" || status=$?
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s += $1} END {print s + 0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s += $1} END {print s + 0}')
echo "summary: ${passed} passed, ${failed} failed"
exit "$status"
