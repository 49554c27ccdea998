#!/usr/bin/env bash
# The whole test suite, with every set-up step it needs on a fresh machine:
# - pymavlink (PyPI) in a virtual environment under target/, as an independent MAVLink peer;
# - then every Rust test in release mode (the integrator tests simulate tens of seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/peers-venv
if ! "$venv/bin/python" -c "import pymavlink" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "pymavlink==2.4.50"
fi
export SKYHOSE_PYTHON="$PWD/$venv/bin/python"
export SKYHOSE_REQUIRE_PEERS=1
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --release --locked 2>&1 | tee "$log" || status=$?
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s += $1} END {print s + 0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s += $1} END {print s + 0}')
echo "summary: ${passed} passed, ${failed} failed"
exit "$status"
