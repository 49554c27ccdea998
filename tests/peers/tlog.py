"""pymavlink reads a .tlog skyhose wrote: counts per (source system, message type), and
whether the timestamps are monotonic Unix times. Prints JSON.

usage: tlog.py FILE
"""
import json
import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

m = mavutil.mavlink_connection(sys.argv[1])
counts, last, monotonic, first = {}, 0.0, True, None
while True:
    msg = m.recv_match()
    if msg is None:
        break
    if msg.get_type() == "BAD_DATA":
        counts["BAD_DATA"] = counts.get("BAD_DATA", 0) + 1
        continue
    key = f"{msg.get_srcSystem()}:{msg.get_type()}"
    counts[key] = counts.get(key, 0) + 1
    t = getattr(msg, "_timestamp", 0.0)
    first = first or t
    monotonic = monotonic and t >= last
    last = t
print(json.dumps({"counts": counts, "monotonic": monotonic, "first": first, "last": last}))
