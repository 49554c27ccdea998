"""pymavlink as a ground station against `skyhose emulate`: commands outside the dialect, arm,
send one attitude setpoint and switch to OFFBOARD at once (PX4's rule: a setpoint fresher than
COM_OF_LOSS_T is enough), stream, and report what the vehicle did, as JSON."""
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port = int(sys.argv[1])
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
hb = m.wait_heartbeat(timeout=10)
out = {"type": hb.type, "autopilot": hb.autopilot, "sysid": m.target_system}


def ack(command, timeout=3.0):
    end = time.time() + timeout
    while time.time() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if a is not None and a.command == command:
            return a.result
    return None


# Commands outside the dialect, and one as COMMAND_INT: every one gets an answer (PX4 says
# MAV_RESULT_UNSUPPORTED = 3 for those it does not know), the command id echoed.
m.mav.command_long_send(m.target_system, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
out["unknown_long_ack"] = ack(31999)
m.mav.command_int_send(m.target_system, 1, 0, 42424, 0, 0, 0, 0, 0, 0, 0, 0, 0)
out["unknown_int_ack"] = ack(42424)
m.mav.command_int_send(m.target_system, 1, 0, 192, 0, 0, 0, 0, 0, 0, 0, 0, 0)
out["reposition_int_ack"] = ack(192)
m.mav.command_long_send(m.target_system, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
out["arm_ack"] = ack(400)
yaw = 0.3  # NED heading, clockwise from north
q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
start = time.time()
mode_ack = None
last_q = None
last_hb = None
while time.time() - start < 3.0:
    m.mav.set_attitude_target_send(0, m.target_system, 1, 7, q, 0, 0, 0, 0.64)
    if mode_ack is None:
        m.mav.command_long_send(m.target_system, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)
        mode_ack = ack(176)
    for msg in iter(lambda: m.recv_match(blocking=False), None):
        if msg.get_type() == "ATTITUDE_QUATERNION":
            last_q = [msg.q1, msg.q2, msg.q3, msg.q4]
        elif msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == m.target_system:
            last_hb = {"custom_mode": msg.custom_mode, "base_mode": msg.base_mode}
    time.sleep(0.02)
out.update({"mode_ack": mode_ack, "commanded_q": q, "last_q": last_q, "last_heartbeat": last_hb})
print(json.dumps(out))
