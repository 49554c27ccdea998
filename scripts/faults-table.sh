#!/bin/sh
# The faults table of docs/robustness.md over many seeds, with `skyhose rehearse`: the
# air-start team (configs/bench-air.toml) flies configs/missions/faults.json under one fault
# per row; the seeds vary the sensor noise and the jitter draws. Prints a Markdown table.
# Usage: scripts/faults-table.sh [SEEDS] (default 32); run from the repository after a
# release build.
set -eu
seeds=${1:-32}
bin=${SKYHOSE:-target/release/skyhose}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| fault | severity | completed | worst median [m] | p95 [m] | worst [m] | failsafes | flights/s |"
echo "| --- | --- | ---: | ---: | ---: | ---: | --- | ---: |"
row() {
  name=$1; severity=$2; conditions=$3
  if [ -f "$conditions" ]; then cp "$conditions" "$tmp/c.toml"; else printf '%b' "$conditions" > "$tmp/c.toml"; fi
  start=$(date +%s.%N)
  "$bin" rehearse --config configs/bench-air.toml --mission configs/missions/faults.json \
    --conditions "$tmp/c.toml" --seeds "$seeds" --report "$tmp/r.json" > "$tmp/out.txt" 2>&1 \
    || { echo "| $name | $severity | failed: $(tail -1 "$tmp/out.txt") |"; return; }
  end=$(date +%s.%N)
  jq -r --arg n "$name" --arg s "$severity" --arg rate "$(echo "$seeds / ($end - $start)" | bc -l)" \
    '"| \($n) | \($s) | \(.outcomes.completed // 0)/\(.flights) | \(.x0_error.median*1000|round/1000) | \(.x0_error.p95*1000|round/1000) | \(.x0_error.worst*1000|round/1000) | \(.failsafes|to_entries|map("\(.key) \(.value)")|join(", ")) | \($rate|tonumber*100|round/100) |"' \
    "$tmp/r.json"
}
row "none" "—" ""
for loss in 0.1 0.2 0.3 0.4; do row "packet loss (both ways)" "$loss" "[sensors]\nloss = $loss\n"; done
for ms in 0.0 0.025 0.05 0.1; do row "latency + 0–10 ms jitter" "$ms s" "[sensors]\nlatency = $ms\njitter = 0.01\n"; done
for k in 0.9 0.8; do row "vehicle 1 weaker" "x$k" "[plant]\nthrust_effectiveness = [1.0, $k]\n"; done
for m in 1.1 1.2; do row "hose heavier" "x$m" "[plant]\nhose_mass_scale = $m\n"; done
for g in 1.0 2.0 3.0; do
  row "gust north, 2 s, at τ = 4 s" "$g m/s²" "[gusts]\ncount = 1\npeak = $g\nduration = 2.0\ntau = 4.0\nheading = 90.0\n"
done
row "motor lag" "30 ms" "[plant]\nmotor_lag = 0.03\n"
row "field day" "configs/conditions/field-day.toml" configs/conditions/field-day.toml
