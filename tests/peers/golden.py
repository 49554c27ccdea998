"""pymavlink as an independent peer for skyhose's MAVLink codec.

`encode`: prints MAVLink 2 frames (hex, one per line) that pymavlink builds.
`decode HEX`: parses one frame with pymavlink and prints its fields as JSON.
"""
import json
import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402


def encode():
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
    mav.seq = 7
    msgs = [
        mavlink2.MAVLink_attitude_quaternion_message(12500, 0.9238795, 0.0, 0.0, 0.3826834, 0.1, -0.2, 0.3, [0, 0, 0, 0]),
        mavlink2.MAVLink_local_position_ned_message(3000, 2.0, 1.0, -3.0, 0.25, -0.5, -1.0),
        mavlink2.MAVLink_highres_imu_message(1000000, 0.0, 0.0, -9.81, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0, 0, 0),
        mavlink2.MAVLink_heartbeat_message(2, 12, 128 | 1, 6 << 16, 4, 3),
    ]
    for m in msgs:
        print(m.pack(mav).hex())


def decode(hexframe):
    mav = mavlink2.MAVLink(None)
    msg = mav.parse_char(bytearray.fromhex(hexframe))
    fields = {k: getattr(msg, k) for k in msg.get_fieldnames()}
    fields["_type"] = msg.get_type()
    fields["_sys"] = msg.get_srcSystem()
    print(json.dumps(fields, default=list))


if __name__ == "__main__":
    if sys.argv[1] == "encode":
        encode()
    else:
        decode(sys.argv[2])
