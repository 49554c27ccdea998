#!/bin/sh
# Issue 18's table of docs/robustness.md: each row a `skyhose rehearse` of SEEDS seeds of
# configs/missions/faults.json by the air-start team, the default cascade
# (configs/bench-air.toml) and the offset-free one
# (configs/bench-air-offset-free.toml: `[control] offset_free = true`) side by side.
# Prints a Markdown table.
# Usage: scripts/wind-table.sh [SEEDS] (default 32), from the repository after a release build.
set -eu
seeds=${1:-32}
bin=${SKYHOSE:-target/release/skyhose}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
drag='hose_diameter = 0.038\nrotor_drag = 0.15\nbody_drag_area = 0.02\n'
cell() {
  "$bin" rehearse --config "configs/$1.toml" --mission configs/missions/faults.json \
    --conditions "$tmp/c.toml" --seeds "$seeds" --report "$tmp/r.json" > "$tmp/out.txt" 2>&1 || true
  jq -r '"\(.outcomes.completed // 0)/\(.flights) | \(if .x0_error then "\(.x0_error.median*1000|round/1000) | \(.x0_error.p95*1000|round/1000) | \(.x0_error.worst*1000|round/1000)" else "– | – | –" end) | \(.failsafes|to_entries|map("\(.key) \(.value)")|join(", "))"' "$tmp/r.json"
}
echo "| condition | default: completed | median [m] | p95 [m] | worst [m] | failsafes | offset-free: completed | median [m] | p95 [m] | worst [m] | failsafes |"
echo "| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |"
row() {
  printf '%b' "$2" > "$tmp/c.toml"
  echo "| $1 | $(cell bench-air) | $(cell bench-air-offset-free) |"
}
row "no fault" ""
for g in 1.0 2.0 3.0; do
  row "gust on every mass, ½(1 − cos) 2 s, $g m/s²" "[gusts]\ncount = 1\npeak = $g\nduration = 2.0\ntau = 4.0\nheading = 90.0\n"
done
for w in 5.0 8.0; do row "steady wind $w m/s north, hose + vehicle drag" "[wind]\nspeed = $w\nheading = 90.0\n[plant]\n$drag"; done
for s in 1.0 2.0; do
  row "wind 5 m/s + Dryden σ_u $s m/s" "[wind]\nspeed = 5.0\nheading = 90.0\nturbulence = $s\n[plant]\n$drag"
done
row "hose 30 % heavier" "[plant]\nhose_mass_scale = 1.3\n"
row "hose filling dry → 1.5× in 10 s from τ = 2 s" "[plant]\nfilling = { tau = 2.0, duration = 10.0, wet_scale = 1.5 }\n"
row "charged hose: bending 0.2 N m, 0.01 N m s per joint" "[plant]\nbending_stiffness = 0.2\nbending_damping = 0.01\n"
