#!/usr/bin/env python3
"""A fake ArduSub vehicle for diversign's MAVLink tests (pymavlink, loopback only).

Usage: fake_ardusub.py PORT PLAN_JSON OUT_JSON
PLAN_JSON: [{"until": EPOCH_SECONDS, "armed": bool, "silent": bool}, ...]; the script ends after the
last phase. It listens on udpin:127.0.0.1:PORT, sends a 1 Hz HEARTBEAT (type SUBMARINE, ArduPilot,
armed flag per phase, custom_mode = the last mode set) unless silent, obeys MAV_CMD_DO_SET_MODE,
and writes every message it received, with its epoch time, to OUT_JSON.
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port, plan, out = int(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3]
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1, dialect="ardupilotmega")
mav = mavutil.mavlink
log, mode, last_hb, peer = [], 2, 0.0, False
while True:
    now = time.time()
    phase = next((p for p in plan if now < p["until"]), None)
    if phase is None:
        break
    if peer and not phase.get("silent") and now - last_hb >= 1.0:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if phase.get("armed") else 0)
        m.mav.heartbeat_send(mav.MAV_TYPE_SUBMARINE, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, mav.MAV_STATE_ACTIVE)
        last_hb = now
    msg = m.recv_match(blocking=True, timeout=0.01)
    if msg is None or msg.get_type() == "BAD_DATA":
        continue
    peer = True
    rec = {"t": now, "type": msg.get_type(), "sys": msg.get_srcSystem(), "comp": msg.get_srcComponent()}
    if msg.get_type() == "MANUAL_CONTROL":
        rec.update(x=msg.x, y=msg.y, z=msg.z, r=msg.r, target=msg.target)
    elif msg.get_type() == "COMMAND_LONG":
        rec.update(command=msg.command, param2=msg.param2)
        if msg.command == mav.MAV_CMD_DO_SET_MODE and phase.get("armed"):
            mode = int(msg.param2)
    elif msg.get_type() == "HEARTBEAT":
        rec.update(mavtype=msg.type)
    log.append(rec)
json.dump(log, open(out, "w"))
