"""pymavlink as a fake vehicle (sysid 1, quadrotor, PX4): sends heartbeats to a ground
station port, and reports what the ground station sent back, as JSON."""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port = int(sys.argv[1])
m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
heartbeats, setpoints, other = [], [], []
start = time.time()
last_hb = 0.0
while time.time() - start < 2.5:
    if time.time() - last_hb > 0.1:
        m.mav.heartbeat_send(2, 12, 129, 3 << 16, 4)
        last_hb = time.time()
    msg = m.recv_match(blocking=True, timeout=0.02)
    if msg is None:
        continue
    t = msg.get_type()
    if t == "HEARTBEAT":
        heartbeats.append({"sys": msg.get_srcSystem(), "comp": msg.get_srcComponent(), "type": msg.type})
    elif t == "SET_ATTITUDE_TARGET":
        setpoints.append({"sys": msg.get_srcSystem(), "target": msg.target_system, "mask": msg.type_mask,
                          "q": list(msg.q), "thrust": msg.thrust})
    else:
        other.append(t)
print(json.dumps({"heartbeats": heartbeats[:3], "n_heartbeats": len(heartbeats), "setpoints": setpoints[-3:],
                  "n_setpoints": len(setpoints), "other": other[:5]}))
