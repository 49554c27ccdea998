#!/usr/bin/env bash
# The whole test suite, with every set-up step it needs on a fresh machine:
# - pymavlink and MAVProxy (PyPI) in a virtual environment under target/, as independent
#   MAVLink peers (MAVProxy without its optional GUI/map dependencies: headless needs none);
# - then every Rust test in release mode (the integrator tests simulate tens of seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/peers-venv
if ! "$venv/bin/python" -c "import pymavlink, serial, requests" 2>/dev/null || [ ! -f "$venv/bin/mavproxy.py" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "pymavlink==2.4.50" "pyserial==3.5" "requests==2.32.3"
  "$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps "MAVProxy==1.8.75"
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
