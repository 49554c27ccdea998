#!/bin/sh
# Validate and fly a mission on a running `skyhose serve` with curl, printing its progress.
# Usage: TOKEN=... [URL=http://127.0.0.1:8080] [MISSION=file.json] examples/mission.sh
# Without MISSION: hold, move 1 m east, track the paper's trajectory scaled down, land (the
# team must be flying; with the default ground start use examples/mission.py, or a MISSION
# with a takeoff step). Exits 0 when the mission completes.
set -eu
URL=${URL:-http://127.0.0.1:8080}
API="$URL/api/v1"
AUTH="Authorization: Bearer ${TOKEN:?set TOKEN to the service's bearer token}"
if [ -n "${MISSION:-}" ]; then BODY=$(cat "$MISSION"); else
BODY='{"name": "demo-sh", "steps": [
  {"kind": "hold", "duration": 2},
  {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8},
  {"kind": "track", "trajectory": {"kind": "paper", "scale": 0.25, "speed": 0.5}, "duration": 16, "ramp": 4},
  {"kind": "land"}]}'
fi
code=$(curl -s -o /tmp/skyhose-validate.$$ -w '%{http_code}' -X POST -H "$AUTH" -H 'Content-Type: application/json' -d "$BODY" "$API/missions/validate")
echo "validate: HTTP $code $(cat /tmp/skyhose-validate.$$)"; rm -f /tmp/skyhose-validate.$$
[ "$code" = 200 ] || exit 1
id=$(curl -sf -X POST -H "$AUTH" -H 'Content-Type: application/json' -d "$BODY" "$API/missions" | sed 's/.*"id":\([0-9]*\).*/\1/')
curl -sf -X POST -H "$AUTH" "$API/missions/$id/start" > /dev/null
echo "mission $id started"
last=""
i=0
while [ $i -lt 400 ]; do
  state=$(curl -sf "$API/missions/$id" | sed 's/.*"state":"\([a-z]*\)".*/\1/')
  if [ "$state" != "$last" ]; then echo "mission $id: $state"; last=$state; fi
  case $state in completed) exit 0 ;; aborted|failed) exit 1 ;; esac
  sleep 0.5; i=$((i + 1))
done
echo "timed out"; exit 1
