"""pymavlink as a fake ArduPilot Copter fleet (one socket per vehicle, sysid 1..n): each sends
heartbeats (ARDUPILOTMEGA, armed, STABILIZE until asked for a mode), ATTITUDE_QUATERNION and
LOCAL_POSITION_NED of a fixed hover pose, answers DO_SET_MODE with COMMAND_ACK and takes the
mode; reports what the ground station sent, as JSON.

usage: ardupilot.py PORT_BASE SECONDS  x y z qw qx qy qz  [x y z qw qx qy qz ...]  (NED, per vehicle)

Parameters answer PARAM_REQUEST_READ by name (ArduPilot's C-cast encoding), from
SKYHOSE_AP_PARAMS ("NAME=VALUE,..."; default GUID_OPTIONS=8,FS_GCS_ENABLE=5, as set up for
skyhose).
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

base, seconds = int(sys.argv[1]), float(sys.argv[2])
poses = [list(map(float, sys.argv[3 + 7 * k: 10 + 7 * k])) for k in range((len(sys.argv) - 3) // 7)]
links = [mavutil.mavlink_connection(f"udpout:127.0.0.1:{base + k}", source_system=k + 1, source_component=1)
         for k in range(len(poses))]
mode = [0] * len(links)
params = dict((kv.split("=")[0], float(kv.split("=")[1]))
              for kv in os.environ.get("SKYHOSE_AP_PARAMS", "GUID_OPTIONS=8,FS_GCS_ENABLE=5").split(","))
seen = [{"mode_requests": [], "setpoints": 0, "masks": set(), "thrust_range": [1.0, 0.0], "unit_q": True,
         "gcs_heartbeats": 0, "mode_at": None, "param_reads": []} for _ in links]
start = time.time()
next_hb = [0.0] * len(links)
next_tel = 0.0
while time.time() - start < seconds:
    now = time.time() - start
    for k, m in enumerate(links):
        if now >= next_hb[k]:
            base_mode = 128 | 1  # armed, custom mode enabled
            m.mav.heartbeat_send(2, 3, base_mode, mode[k], 4)  # quadrotor, ArduPilotMega
            next_hb[k] = now + 1.0
    if now >= next_tel:
        next_tel = now + 0.02
        ms = int(now * 1000)
        for k, m in enumerate(links):
            x, y, z, qw, qx, qy, qz = poses[k]
            m.mav.attitude_quaternion_send(ms, qw, qx, qy, qz, 0.0, 0.0, 0.0)
            m.mav.local_position_ned_send(ms, x, y, z, 0.0, 0.0, 0.0)
    for k, m in enumerate(links):
        while True:
            msg = m.recv_match(blocking=False)
            if msg is None:
                break
            t = msg.get_type()
            s = seen[k]
            if t == "HEARTBEAT" and msg.get_srcSystem() == 255:
                s["gcs_heartbeats"] += 1
            elif t == "COMMAND_LONG" and msg.command == 176 and msg.target_system == k + 1:  # DO_SET_MODE
                s["mode_requests"].append([msg.param1, msg.param2])
                m.mav.command_ack_send(176, 0, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
                mode[k] = int(msg.param2)
                s["mode_at"] = s["mode_at"] or now
                next_hb[k] = now  # report the new mode at once
            elif t == "PARAM_REQUEST_READ" and msg.target_system == k + 1:
                name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
                s["param_reads"].append(name)
                if name in params:
                    m.mav.param_value_send(name.encode(), params[name], 6, len(params), list(params).index(name))
            elif t == "SET_ATTITUDE_TARGET" and msg.target_system == k + 1:
                s["setpoints"] += 1
                s["masks"].add(msg.type_mask)
                s["thrust_range"] = [min(s["thrust_range"][0], msg.thrust), max(s["thrust_range"][1], msg.thrust)]
                s["unit_q"] = s["unit_q"] and abs(sum(c * c for c in msg.q) - 1.0) < 1e-4
    time.sleep(0.002)
for s in seen:
    s["masks"] = sorted(s["masks"])
print(json.dumps(seen))
