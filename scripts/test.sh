#!/usr/bin/env bash
# The whole test suite, with every set-up step it needs on a fresh machine:
# - pymavlink, MAVProxy and MAVSDK (PyPI) in a virtual environment under target/, as
#   independent MAVLink peers (MAVProxy without its optional GUI/map dependencies: headless
#   needs none; MAVSDK 4 is the C++ library through its Python binding, no server process);
# - schemathesis (PyPI) for the API's contract against its OpenAPI document;
# - Debian's Chromium and playwright-core (npm) for the dashboard's browser tests;
# - Debian's slurm-wlm and munge for a one-node cluster (the sharded rehearsal test);
# - then every Rust test in release mode (the integrator tests simulate tens of seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/peers-venv
if ! "$venv/bin/python" -c "import pymavlink, serial, requests, mavsdk" 2>/dev/null || [ ! -f "$venv/bin/mavproxy.py" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "pymavlink==2.4.50" "pyserial==3.5" "requests==2.32.3" "mavsdk==4.1.0"
  "$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps "MAVProxy==1.8.75"
fi
export SKYHOSE_PYTHON="$PWD/$venv/bin/python"
# schemathesis (PyPI) against the API's OpenAPI document, in its own environment.
schema=target/schema-venv
if ! "$schema/bin/schemathesis" --version 2>/dev/null | grep -q "4.32.5"; then
  python3 -m venv "$schema"
  "$schema/bin/pip" install --quiet --disable-pip-version-check "schemathesis==4.32.5" "hypothesis==6.173.2"
fi
export SKYHOSE_SCHEMATHESIS="$PWD/$schema/bin/schemathesis"
# The dashboard's browser tests: Debian's Chromium (software rendering, no GPU) and
# playwright-core from npm, pinned, under target/ (no browser download: Debian's is used).
if ! command -v chromium >/dev/null; then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq && $sudo apt-get install -y -qq chromium >/dev/null
fi
# A one-node Slurm cluster for the sharded rehearsal test (tests/slurm.rs starts it):
# Debian's slurm-wlm and munge.
if ! command -v sbatch >/dev/null || [ ! -x /usr/sbin/munged ]; then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq && $sudo apt-get install -y -qq slurm-wlm munge >/dev/null
fi
web=target/web-test
if ! cmp -s tests/web/package-lock.json "$web/package-lock.json" || [ ! -d "$web/node_modules/playwright-core" ]; then
  mkdir -p "$web"
  cp tests/web/package.json tests/web/package-lock.json "$web/"
  (cd "$web" && npm ci --silent --no-audit --no-fund)
fi
export SKYHOSE_WEB_MODULES="$PWD/$web"
export SKYHOSE_REQUIRE_PEERS=1
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --release --locked --no-fail-fast 2>&1 | tee "$log" || status=$?
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s += $1} END {print s + 0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s += $1} END {print s + 0}')
echo "summary: ${passed} passed, ${failed} failed"
exit "$status"
