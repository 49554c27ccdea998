"""MAVSDK 4 (the C++ library through its Python binding, no server process) against
`skyhose emulate`, as it connects to PX4 SITL or ArduPilot SITL: read telemetry, read and set
a parameter, arm, take off, hold, fly offboard attitude + thrust the way MAVSDK's own example
does (one setpoint, then start at once), stop offboard, land. Prints what it saw, as JSON.

usage: mavsdk_fly.py PORT PROFILE   (PROFILE: px4 or ardupilot)
"""
import json
import math
import sys
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action.action import Action
from mavsdk.plugins.offboard.offboard import Attitude, Offboard
from mavsdk.plugins.param.param import Param
from mavsdk.plugins.telemetry.telemetry import Telemetry

port, profile = int(sys.argv[1]), sys.argv[2]
out = {"profile": profile, "steps": []}


def step(name, f):
    """Runs f, recording its outcome (the exception's text if it raised)."""
    try:
        value = f()
        out["steps"].append([name, "ok"])
        return value
    except Exception as e:  # noqa: BLE001  (the peer's own errors are the result)
        out["steps"].append([name, f"{type(e).__name__}: {e}"])
        return None


def until(predicate, timeout):
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return False


mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
system = mavsdk.first_autopilot(10.0)
if system is None:
    print(json.dumps({"error": "no autopilot within 10 s"}))
    sys.exit(1)
tel, action, offboard, param = Telemetry(system), Action(system), Offboard(system), Param(system)
time.sleep(1.5)
pos, att, vel, bat = tel.position(), tel.attitude_euler(), tel.velocity_ned(), tel.battery()
health = tel.health()
out["telemetry"] = {
    "relative_altitude_m": pos.relative_altitude_m,
    "latitude_deg": pos.latitude_deg,
    "yaw_deg": att.yaw_deg,
    "velocity_down_m_s": vel.down_m_s,
    "battery_remaining_percent": bat.remaining_percent,
    "flight_mode": tel.flight_mode().name,
    "armed": tel.armed(),
    "health": {k: getattr(health, k) for k in dir(health) if k.startswith("is_")},
}
if profile == "px4":
    out["param_before"] = step("get_param_float COM_OF_LOSS_T", lambda: param.get_param_float("COM_OF_LOSS_T"))
    step("set_param_float COM_OF_LOSS_T 0.8", lambda: param.set_param_float("COM_OF_LOSS_T", 0.8))
    out["param_after"] = step("get_param_float COM_OF_LOSS_T", lambda: param.get_param_float("COM_OF_LOSS_T"))
    out["param_int"] = step("get_param_int COM_OBL_RC_ACT", lambda: param.get_param_int("COM_OBL_RC_ACT"))
else:
    out["param_before"] = step("get_param_int GUID_OPTIONS", lambda: param.get_param_int("GUID_OPTIONS"))
    step("set_param_int GUID_OPTIONS 8", lambda: param.set_param_int("GUID_OPTIONS", 8))
    out["param_after"] = step("get_param_int GUID_OPTIONS", lambda: param.get_param_int("GUID_OPTIONS"))
    out["param_float"] = step("get_param_float GUID_TIMEOUT", lambda: param.get_param_float("GUID_TIMEOUT"))
all_params = step("get_all_params", param.get_all_params)
out["all_params"] = None if all_params is None else len(all_params.int_params) + len(all_params.float_params)
step("arm", action.arm)
out["armed_after_arm"] = until(tel.armed, 3.0)
# A vehicle alone can lift its end of the 1 m hose only so far: the other stands on it.
step("set_takeoff_altitude 0.6", lambda: action.set_takeoff_altitude(0.6))
step("takeoff", action.takeoff)
out["climbed"] = until(lambda: tel.position().relative_altitude_m > 0.5, 20.0)
out["altitude_after_takeoff"] = tel.position().relative_altitude_m
out["mode_in_takeoff"] = tel.flight_mode().name
step("hold", action.hold)
time.sleep(1.5)
out["mode_in_hold"] = tel.flight_mode().name
# MAVSDK's offboard example: one setpoint, then start at once (MAVSDK streams it itself).
roll = 5.0
yaw = tel.attitude_euler().yaw_deg
out["yaw_before_offboard_deg"] = yaw
step("offboard.set_attitude", lambda: offboard.set_attitude(Attitude(roll, 0.0, yaw, 0.55)))
step("offboard.start", offboard.start)
time.sleep(2.0)
out["mode_in_offboard"] = tel.flight_mode().name
out["roll_in_offboard_deg"] = tel.attitude_euler().roll_deg
out["offboard_active"] = step("offboard.is_active", offboard.is_active)
step("offboard.set_attitude level", lambda: offboard.set_attitude(Attitude(0.0, 0.0, yaw, 0.55)))
time.sleep(1.0)
step("offboard.stop", offboard.stop)
step("land", action.land)
time.sleep(0.6)
out["mode_in_land"] = tel.flight_mode().name
out["disarmed_after_land"] = until(lambda: not tel.armed(), 25.0)
time.sleep(1.0)
out["altitude_at_end"] = tel.position().relative_altitude_m
print(json.dumps(out, default=str))
