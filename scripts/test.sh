#!/usr/bin/env bash
# The whole test suite, with every set-up step it needs on a fresh machine.
# Numerical tests run in release mode (the integrator tests simulate tens of seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --locked
