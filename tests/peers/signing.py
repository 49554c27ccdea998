#!/usr/bin/env python3
"""MAVLink 2 signing with pymavlink, an independent implementation, for tests/signing.rs.

  signing.py verify FRAMES KEYHEX  -- FRAMES: length-prefixed (u16 LE) datagrams; prints
                                      {"frames", "verified", "wrong_key_verified"} as JSON
  signing.py send HOST:PORT KEYHEX -- sends one signed HEARTBEAT as sysid 1
"""
import json
import os
import struct
import sys

os.environ["MAVLINK20"] = "1"  # before mavutil: MAVLink 2 frames (signing needs them)
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402


def verifier(key):
    mav = mavlink2.MAVLink(None)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = False
    mav.signing.allow_unsigned_callback = lambda m, msgid: False
    return mav


def count_verified(mav, datagrams):
    ok = 0
    for d in datagrams:
        try:
            msgs = mav.parse_buffer(d) or []
        except mavlink2.MAVError:
            continue
        ok += sum(1 for m in msgs if m.get_type() != "BAD_DATA" and m.get_signed())
    return ok


def main():
    what, arg, keyhex = sys.argv[1:4]
    key = bytes.fromhex(keyhex)
    if what == "verify":
        raw = open(arg, "rb").read()
        datagrams, at = [], 0
        while at + 2 <= len(raw):
            (n,) = struct.unpack_from("<H", raw, at)
            datagrams.append(raw[at + 2 : at + 2 + n])
            at += 2 + n
        wrong = bytes(b ^ 0xFF for b in key)
        print(json.dumps({
            "frames": len(datagrams),
            "verified": count_verified(verifier(key), datagrams),
            "wrong_key_verified": count_verified(verifier(wrong), datagrams),
        }))
    elif what == "send":
        m = mavutil.mavlink_connection("udpout:" + arg, source_system=1, source_component=1)
        m.setup_signing(key, sign_outgoing=True)
        m.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 0, 0, 0)
    else:
        sys.exit("unknown command " + what)


if __name__ == "__main__":
    main()
