"""An autopilot written with pymavlink, as PX4 behaves for offboard control, for testing
hexa's vehicle-link against a MAVLink implementation nobody here wrote.

It listens on udpin:127.0.0.1:0 and prints "port N". It sends a PX4 heartbeat at 1 Hz and, at
10 Hz, LOCAL_POSITION_NED and ATTITUDE of a vehicle at a fixed NED position moving at a fixed
NED velocity with a fixed yaw. It refuses arming (TEMPORARILY_REJECTED) before --arm-after
seconds, accepts it afterwards; accepts DO_SET_MODE and SET_MESSAGE_INTERVAL. It records every
setpoint and command it receives, with its time and whether it was armed, and writes them as
JSON to --out after --duration seconds.
"""

import argparse
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", required=True)
ap.add_argument("--duration", type=float, default=6.0)
ap.add_argument("--arm-after", type=float, default=1.0)
ap.add_argument("--ned", default="1,2,-3")
ap.add_argument("--vel", default="0.5,0,0")
ap.add_argument("--yaw", type=float, default=0.0)
ap.add_argument("--yawspeed", type=float, default=0.0)
ap.add_argument("--signing-key", default="")
ap.add_argument("--firmware", choices=["px4", "ardupilot"], default="px4",
                help="which autopilot to announce (heartbeat autopilot type and custom modes)")
ap.add_argument("--odometry", action="store_true",
                help="send ODOMETRY (local NED pose, body-FRD velocity) instead of "
                     "LOCAL_POSITION_NED and ATTITUDE; --vel is then in the body frame")
args = ap.parse_args()

m = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
if args.signing_key:
    m.setup_signing(bytes.fromhex(args.signing_key), sign_outgoing=True, allow_unsigned_callback=None)
print("port", m.port.getsockname()[1], flush=True)

mav = m.mav
ardupilot = args.firmware == "ardupilot"
autopilot = mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if ardupilot else mavutil.mavlink.MAV_AUTOPILOT_PX4
# Custom modes: ArduCopter's numbers (STABILIZE 0, LOITER 5) or PX4's main/sub mode bits.
HOLD = 5 if ardupilot else (4 << 16) | (3 << 24)
MANUAL = 0 if ardupilot else 1 << 16
armed = False
mode = MANUAL
armed_at = None
t0 = time.monotonic()
x, y, z = (float(v) for v in args.ned.split(","))
vx, vy, vz = (float(v) for v in args.vel.split(","))
setpoints, commands, refused_arm = [], [], 0
next_hb = next_tel = t0


def now():
    return time.monotonic() - t0


while now() < args.duration:
    t = time.monotonic()
    if t >= next_hb:
        base = mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
        mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_HEXAROTOR, autopilot, base, mode, 4 if armed else 3)
        next_hb += 1.0
    if t >= next_tel:
        ms = int(now() * 1000)
        if args.odometry:
            q = [math.cos(args.yaw / 2), 0.0, 0.0, math.sin(args.yaw / 2)]
            nan21 = [float("nan")] * 21
            mav.odometry_send(ms * 1000, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                              mavutil.mavlink.MAV_FRAME_BODY_FRD, x, y, z, q, vx, vy, vz,
                              0.0, 0.0, args.yawspeed, nan21, nan21)
        else:
            mav.attitude_send(ms, 0.0, 0.0, args.yaw, 0.0, 0.0, args.yawspeed)
            mav.local_position_ned_send(ms, x, y, z, vx, vy, vz)
        next_tel += 0.1
    msg = m.recv_match(blocking=True, timeout=0.005)
    if msg is None:
        continue
    kind = msg.get_type()
    if kind == "SET_POSITION_TARGET_LOCAL_NED":
        setpoints.append({
            "t": now(), "armed": armed, "frame": msg.coordinate_frame, "type_mask": msg.type_mask,
            "vx": msg.vx, "vy": msg.vy, "vz": msg.vz, "yaw_rate": msg.yaw_rate,
            "time_boot_ms": msg.time_boot_ms, "target": [msg.target_system, msg.target_component],
            "source": [msg.get_srcSystem(), msg.get_srcComponent()],
        })
    elif kind == "COMMAND_LONG":
        commands.append({"t": now(), "command": msg.command, "params": [msg.param1, msg.param2, msg.param3]})
        result = mavutil.mavlink.MAV_RESULT_ACCEPTED
        if msg.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if now() < args.arm_after:
                result = mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED
                refused_arm += 1
            elif msg.param1 == 1 and not armed:
                armed, mode, armed_at = True, HOLD, now()
        elif msg.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
            mode = int(msg.param2) if ardupilot else (int(msg.param2) << 16) | (int(msg.param3) << 24)
        mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

json.dump({"setpoints": setpoints, "commands": commands, "armed_at": armed_at,
           "refused_arm": refused_arm, "final_mode": mode}, open(args.out, "w"))
print("done", len(setpoints), file=sys.stderr)
