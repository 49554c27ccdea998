#!/usr/bin/env python3
"""Validate and fly a mission on a running `skyhose serve`, printing its progress.

Usage: mission.py [--url http://127.0.0.1:8080] --token TOKEN [--mission FILE.json]

Without --mission it flies the demo: take off to 2.5 m, hold, move 1 m east, track the
paper's trajectory scaled to a quarter, land (with --no-takeoff: the team is already flying,
and the take-off step is left out). Exits 0 when the mission completes, 1 otherwise.
Needs only `requests`.
"""
import argparse
import json
import sys
import time

import requests


def demo(takeoff):
    steps = [{"kind": "takeoff", "height": 2.5}] if takeoff else []
    steps += [
        {"kind": "hold", "duration": 2},
        {"kind": "move", "formation": {"offset": [1, 0, 0]}, "duration": 8},
        {"kind": "track", "trajectory": {"kind": "paper", "scale": 0.25, "speed": 0.5}, "duration": 16, "ramp": 4},
        {"kind": "land"},
    ]
    return {"name": "demo", "steps": steps}


def read(url):
    """GET url as JSON; None (and the error printed) if the service did not answer 200."""
    try:
        r = requests.get(url, timeout=10)
    except requests.RequestException as e:
        print("GET %s: %s" % (url, e))
        return None
    if r.status_code != 200:
        print("GET %s: %d %s" % (url, r.status_code, r.text))
        return None
    return r.json()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--token", required=True)
    ap.add_argument("--mission")
    ap.add_argument("--no-takeoff", action="store_true")
    ap.add_argument("--timeout", type=float, default=180.0)
    a = ap.parse_args()
    api = a.url.rstrip("/") + "/api/v1"
    auth = {"Authorization": "Bearer " + a.token}
    mission = json.load(open(a.mission)) if a.mission else demo(not a.no_takeoff)

    r = requests.post(api + "/missions/validate", json=mission, headers=auth, timeout=10)
    if r.status_code != 200:
        print("invalid:", r.json()["message"])
        return 1
    v = r.json()["assessment"]
    print("valid: ~%.0f s, peak tilt %.1f deg, peak thrust %.0f %%" % (v["duration"], v["peak_tilt_deg"], 100 * v["peak_thrust_fraction"]))
    m = requests.post(api + "/missions", json=mission, headers=auth, timeout=10).json()
    r = requests.post(api + "/missions/%d/start" % m["id"], headers=auth, timeout=10)
    if r.status_code != 200:
        print("start refused:", r.json()["message"])
        return 1
    print("mission %d started" % m["id"])
    end = time.time() + a.timeout
    last = None
    worst = 0.0
    while time.time() < end:
        rec, st = read(api + "/missions/%d" % m["id"]), read(api + "/status")
        if rec is None or st is None:
            time.sleep(0.5)
            continue
        err = (st.get("tracking") or {}).get("x0")
        # Tracking is judged from the second flown step on (the first absorbs the hand-over).
        first = 1 if mission["steps"][0]["kind"] == "takeoff" else 0
        if rec["state"] == "running" and st["team"]["mode"] == "flying" and err is not None and (rec["step"] or 0) > first:
            worst = max(worst, err)
        line = (rec["state"], rec["step"], st["team"]["mode"])
        if line != last:
            print("t = %6.1f s  mission %-9s step %s  team %-10s |x0 - x0d| = %s" % (st["t"], rec["state"], rec["step"], st["team"]["mode"], "%.3f m" % err if err is not None else "-"))
            last = line
        if rec["state"] in ("completed", "aborted", "failed"):
            print("mission %d %s (%s); largest |x0 - x0d| after the first step: %.3f m" % (m["id"], rec["state"], rec["reason"], worst))
            return 0 if rec["state"] == "completed" else 1
        time.sleep(0.5)
    print("timed out")
    return 1


if __name__ == "__main__":
    sys.exit(main())
