#!/bin/sh
# Issue 19's table of docs/robustness.md: each row a `skyhose rehearse` of SEEDS seeds of
# configs/missions/faults.json by the air-start team (configs/bench-air.toml, or
# configs/bench-air-mixed.toml for the mixed team), default sensors, the emulated vehicles
# running the autopilot loops the row names. CONFIG (default bench-air) picks the service's
# cascade; the mixed row uses CONFIG-mixed. Prints a Markdown table.
# Usage: scripts/autopilot-table.sh [SEEDS] [CONFIG], from the repository after a release build.
set -eu
seeds=${1:-32}
config=${2:-bench-air}
bin=${SKYHOSE:-target/release/skyhose}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# A 0.85 kg vehicle as built: J of a 450 frame of that mass, 0.225 m arms.
frame='inertia = [0.01, 0.01, 0.018]\narm_length = 0.225\n'
cell() {
  "$bin" rehearse --config "configs/$1.toml" --mission configs/missions/faults.json \
    --conditions "$tmp/c.toml" --seeds "$seeds" --report "$tmp/r.json" > "$tmp/out.txt" 2>&1 || true
  jq -r '"\(.outcomes.completed // 0)/\(.flights) | \(if .x0_error then "\(.x0_error.median*1000|round) | \(.x0_error.p95*1000|round) | \(.x0_error.worst*1000|round)" else "– | – | –" end) | \(if .x0_error_after_first_step then "\(.x0_error_after_first_step.worst*1000|round)" else "–" end) | \(if .longest_saturation then "\(.longest_saturation.worst*100|round/100)" else "–" end) | \(.failsafes|to_entries|map("\(.key) \(.value)")|join(", "))"' "$tmp/r.json"
}
echo "| vehicles | completed | median [mm] | p95 [mm] | worst [mm] | worst after the first step [mm] | longest saturation [s] | failsafes |"
echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"
row() {
  printf '%b' "$3" > "$tmp/c.toml"
  echo "| $1 | $(cell "$2") |"
}
row "geometric loop (the service's own model)" "$config" ""
row "PX4 defaults" "$config" "[autopilot]\nkind = \"px4\"\n$frame"
row "ArduPilot defaults" "$config" "[autopilot]\nkind = \"ardupilot\"\n$frame"
row "PX4, attitude loop twice as slow (MC_ROLL_P, MC_PITCH_P 3.25)" "$config" \
  "[autopilot]\nkind = \"px4\"\n$frame\nparams = { MC_ROLL_P = 3.25, MC_PITCH_P = 3.25 }\n"
for lag in 0.015 0.030 0.050; do
  row "PX4, motor lag $lag s" "$config" "[plant]\nmotor_lag = $lag\n[autopilot]\nkind = \"px4\"\n$frame"
done
row "PX4, motors' thrust curve 0.5, THR_MDL_FAC 0 (the service assumes linear)" "$config" \
  "[autopilot]\nkind = \"px4\"\n$frame\nthrust_curve = 0.5\n"
row "PX4, linear motors, THR_MDL_FAC 0.5" "$config" \
  "[autopilot]\nkind = \"px4\"\n$frame\nthrust_curve = 0.0\nparams = { THR_MDL_FAC = 0.5 }\n"
row "mixed: PX4 0.85 kg + ArduPilot 1.5 kg" "$config-mixed" \
  "[autopilot]\nkind = \"px4\"\n$frame\n[[vehicle]]\n[[vehicle]]\nkind = \"ardupilot\"\ninertia = [0.015, 0.015, 0.026]\n"
