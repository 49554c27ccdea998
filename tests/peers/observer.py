"""pymavlink as an observer on a forwarding endpoint of `skyhose serve` (as QGroundControl
listens on udp 14550): which systems it sees and their modes, the ground station's heartbeat,
whether a command and a parameter write are refused or passed, and the parameter list it
loads. Prints JSON.

usage: observer.py PORT SECONDS
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port, seconds = int(sys.argv[1]), float(sys.argv[2])
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254, source_component=190)
seen = {}
out = {"systems": seen, "disarm_ack": None, "param_values": {}, "param_set_echo": None}
start = time.time()
sent_disarm = sent_list = sent_set = False
while time.time() - start < seconds:
    now = time.time() - start
    if now > 4.0 and not sent_disarm:
        # A kill switch from an observer: force-disarm vehicle 1 in flight.
        m.mav.command_long_send(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)
        sent_disarm = True
    if now > 4.5 and not sent_list:
        m.mav.param_request_list_send(1, 1)
        sent_list = True
    if now > 6.0 and not sent_set:
        m.mav.param_set_send(2, 1, b"MPC_TKO_SPEED", 0.45, 9)
        sent_set = True
    msg = m.recv_match(blocking=True, timeout=0.05)
    if msg is None:
        continue
    t, src = msg.get_type(), msg.get_srcSystem()
    if t == "HEARTBEAT":
        s = seen.setdefault(str(src), {"heartbeats": 0})
        s["heartbeats"] += 1
        s.update({"type": msg.type, "autopilot": msg.autopilot, "custom_mode": msg.custom_mode,
                  "armed": bool(msg.base_mode & 128), "mode": mavutil.mode_string_v10(msg)})
    elif t == "COMMAND_ACK" and msg.command == 400:
        out["disarm_ack"] = {"result": msg.result, "from": src}
    elif t == "PARAM_VALUE":
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        out["param_values"].setdefault(str(src), {})[name] = msg.param_value
        # The service reads some parameters itself: only the written value is an echo.
        if src == 2 and name == "MPC_TKO_SPEED" and abs(msg.param_value - 0.45) < 1e-3:
            out["param_set_echo"] = msg.param_value
print(json.dumps(out))
