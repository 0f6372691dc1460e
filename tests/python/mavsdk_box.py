#!/usr/bin/env python3
"""MAVSDK (the official C++ library, through its v4 Python binding) as a ground station flying
a box with body velocities on an autopilot, then stopping offboard and watching it hold.

MAVSDK listens on UDP (``udpin://0.0.0.0:PORT``); the autopilot sends to that port. The
script prints ``port N`` once MAVSDK is bound, so whoever started it can point the autopilot
there. Then it

1. waits for the autopilot and for the health offboard velocity control needs (sensors
   calibrated, local position, armable),
2. arms, sets a zero body velocity, starts offboard,
3. flies the legs (forward, right, back, left at --speed for --leg-s each), each from rest:
   before a leg, and before offboard stops, it commands zero velocity until the vehicle is
   still (horizontal speed below --still-m-s for --settle-s), reading
   ``position_velocity_ned`` and the attitude throughout,
4. stops offboard and watches the hold for --hold-s.

It writes what it saw to --out as JSON and exits 0; any MAVSDK error, or a wait running out
(every wait has a timeout, and --timeout bounds the whole run), ends it non-zero with the
reason on stderr.
"""

import argparse
import json
import math
import os
import socket
import sys
import threading
import time


def fail(msg, code=1):
    print(f"mavsdk_box: {msg}", file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(code)


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("0.0.0.0", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=0, help="UDP port to listen on (0: a free one)")
    ap.add_argument("--out", required=True, help="the JSON record")
    ap.add_argument("--speed", type=float, default=1.0, help="leg speed [m/s]")
    ap.add_argument("--leg-s", type=float, default=3.0, help="leg duration [s]")
    ap.add_argument("--still-m-s", type=float, default=0.15,
                    help="still: horizontal speed below this [m/s]")
    ap.add_argument("--settle-s", type=float, default=0.5,
                    help="still for this long before a leg or the stop [s]")
    ap.add_argument("--settle-timeout", type=float, default=15.0,
                    help="longest wait for the vehicle to be still [s]")
    ap.add_argument("--hold-s", type=float, default=2.0, help="hold watched for [s]")
    ap.add_argument("--connect-timeout", type=float, default=20.0, help="[s]")
    ap.add_argument("--health-timeout", type=float, default=20.0, help="[s]")
    ap.add_argument("--mode-timeout", type=float, default=5.0, help="[s]")
    ap.add_argument("--timeout", type=float, default=120.0, help="the whole run [s]")
    ap.add_argument("--verbose", action="store_true", help="MAVSDK's own log on stderr")
    args = ap.parse_args()

    # The whole run is bounded, whatever blocks (a MAVSDK call, a lost autopilot).
    watchdog = threading.Timer(
        args.timeout, lambda: fail(f"the run took longer than --timeout {args.timeout} s", 3)
    )
    watchdog.daemon = True
    watchdog.start()

    try:
        import mavsdk
        from mavsdk import ComponentType, Configuration, Mavsdk, MavsdkError
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.offboard import Offboard, VelocityBodyYawspeed
        from mavsdk.plugins.telemetry import FlightMode, Telemetry
    except Exception as e:  # noqa: BLE001 - any import failure is reported the same way
        fail(f"cannot import MAVSDK (pip install mavsdk==4.1.0): {e!r}")

    log_lines = []

    def on_log(level, message, file, line):
        log_lines.append(f"{level.name} {message}")
        return not args.verbose  # True: MAVSDK prints nothing itself

    mavsdk.log_subscribe(on_log)

    t0 = time.monotonic()

    def now():
        return time.monotonic() - t0

    record = {
        "mavsdk_version": getattr(mavsdk, "__version__", "?"),
        "speed_m_s": args.speed,
        "leg_s": args.leg_s,
        "positions": [],  # [t, north, east, down, vn, ve, vd]
        "attitude": [],  # [t, roll_deg, pitch_deg, yaw_deg]
        "flight_modes": [],  # [t, mode], on every change
        "legs": [],
        "events": [],  # [t, what]
    }
    lock = threading.Lock()

    def event(what):
        with lock:
            record["events"].append([round(now(), 3), what])
        print(f"mavsdk_box: {now():7.3f} s  {what}", file=sys.stderr, flush=True)

    def write_record():
        with lock:
            record["mavsdk_log_tail"] = log_lines[-60:]
            text = json.dumps(record, indent=1)
        tmp = args.out + ".part"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, args.out)

    def die(msg):
        event(f"FAILED: {msg}")
        record["error"] = msg
        try:
            write_record()
        except OSError:
            pass
        fail(msg)

    port = args.port or free_udp_port()
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    drone = Mavsdk(config)
    url = f"udpin://0.0.0.0:{port}"
    result = drone.add_any_connection(url)
    if result.name != "SUCCESS":
        die(f"MAVSDK {drone.version()} cannot listen on {url}: {result.name}")
    record["mavsdk_core_version"] = drone.version()
    record["port"] = port
    print(f"port {port}", flush=True)
    event(f"MAVSDK {drone.version()} listening on {url}")

    system = drone.first_autopilot(args.connect_timeout)
    if system is None:
        die(f"no autopilot heard within {args.connect_timeout} s on {url}")
    event(
        f"autopilot: system {system.get_system_id()}, components {system.component_ids()}, "
        f"{system.autopilot_type().name}, {system.vehicle_type().name}"
    )
    record["autopilot"] = {
        "system_id": system.get_system_id(),
        "autopilot": system.autopilot_type().name,
        "vehicle": system.vehicle_type().name,
    }

    telemetry = Telemetry(system)
    action = Action(system)
    offboard = Offboard(system)

    latest = {"pv": None, "yaw_deg": None, "mode": None}

    def on_position_velocity(pv, _ud):
        p, v = pv.position, pv.velocity
        row = [
            round(now(), 4),
            p.north_m,
            p.east_m,
            p.down_m,
            v.north_m_s,
            v.east_m_s,
            v.down_m_s,
        ]
        with lock:
            record["positions"].append(row)
            latest["pv"] = row

    def on_attitude(a, _ud):
        with lock:
            record["attitude"].append([round(now(), 4), a.roll_deg, a.pitch_deg, a.yaw_deg])
            latest["yaw_deg"] = a.yaw_deg

    def on_flight_mode(mode, _ud):
        with lock:
            changed = latest["mode"] != mode.name
            latest["mode"] = mode.name
            if changed:
                record["flight_modes"].append([round(now(), 4), mode.name])
        if changed:
            event(f"flight mode {mode.name}")

    subscriptions = [
        (telemetry.unsubscribe_position_velocity_ned,
         telemetry.subscribe_position_velocity_ned(on_position_velocity)),
        (telemetry.unsubscribe_attitude_euler, telemetry.subscribe_attitude_euler(on_attitude)),
        (telemetry.unsubscribe_flight_mode, telemetry.subscribe_flight_mode(on_flight_mode)),
    ]

    def wait_until(what, timeout_s, cond, poll_s=0.05):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if cond():
                return
            time.sleep(poll_s)
        die(f"timed out after {timeout_s} s waiting for {what}")

    def mavsdk_call(what, fn, *a):
        try:
            return fn(*a)
        except MavsdkError as e:
            die(f"{what}: {e}")

    # Health: what offboard velocity control needs (PX4 refuses offboard without a valid local
    # position and velocity; MAVSDK's "armable" is PX4's pre-arm check).
    needed = [
        "is_gyrometer_calibration_ok",
        "is_accelerometer_calibration_ok",
        "is_magnetometer_calibration_ok",
        "is_local_position_ok",
        "is_armable",
    ]
    health = {}

    def healthy():
        h = telemetry.health()
        health.update({k: bool(getattr(h, k)) for k in needed + [
            "is_global_position_ok", "is_home_position_ok"]})
        return all(health[k] for k in needed)

    deadline = time.monotonic() + args.health_timeout
    while not healthy():
        if time.monotonic() > deadline:
            missing = [k for k in needed if not health[k]]
            die(f"health not ok within {args.health_timeout} s: {missing} false ({health})")
        time.sleep(0.1)
    record["health"] = dict(health)
    event(f"health {health}")
    wait_until("a position", args.health_timeout, lambda: latest["pv"] is not None)
    wait_until("an attitude", args.health_timeout, lambda: latest["yaw_deg"] is not None)

    mavsdk_call("arm", action.arm)
    event("armed")
    wait_until("armed telemetry", args.mode_timeout, telemetry.armed)

    def log_leg(leg):
        d = [b - a for a, b in zip(leg["start_ned"], leg["end_ned"])]
        c = [b - a for a, b in zip(leg["start_ned"], leg["settled_ned"])]
        event(f"leg {leg['name']}: in {args.leg_s} s moved N {d[0]:+.2f} E {d[1]:+.2f} "
              f"D {d[2]:+.2f} m, N {c[0]:+.2f} E {c[1]:+.2f} D {c[2]:+.2f} m once still "
              f"(yaw {leg['yaw_mean_deg']:.1f} deg)")

    def fly(forward, right, duration_s):
        mavsdk_call(
            "set_velocity_body",
            offboard.set_velocity_body,
            VelocityBodyYawspeed(forward, right, 0.0, 0.0),
        )
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            if latest["mode"] != FlightMode.OFFBOARD.name:
                die(f"left offboard (now {latest['mode']}) while flying {forward}, {right}")
            time.sleep(0.02)

    def settle(why):
        """Zero velocity until the vehicle has been still for --settle-s."""
        mavsdk_call(
            "set_velocity_body", offboard.set_velocity_body,
            VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0),
        )
        t0_settle = time.monotonic()
        still_since = None
        while True:
            if latest["mode"] != FlightMode.OFFBOARD.name:
                die(f"left offboard (now {latest['mode']}) while settling {why}")
            pv = latest["pv"]
            speed = math.hypot(pv[4], pv[5])
            t = time.monotonic()
            if speed < args.still_m_s:
                still_since = still_since or t
                if t - still_since >= args.settle_s:
                    return t - t0_settle
            else:
                still_since = None
            if t - t0_settle > args.settle_timeout:
                die(f"not still within {args.settle_timeout} s {why}: {speed:.3f} m/s")
            time.sleep(0.02)

    mavsdk_call("set_velocity_body (initial)", offboard.set_velocity_body,
                VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    mavsdk_call("offboard start", offboard.start)
    event("offboard started")
    wait_until(
        "flight mode OFFBOARD", args.mode_timeout,
        lambda: latest["mode"] == FlightMode.OFFBOARD.name,
    )

    legs = [("forward", 1.0, 0.0), ("right", 0.0, 1.0), ("back", -1.0, 0.0), ("left", 0.0, -1.0)]
    for i, (name, fwd, rgt) in enumerate(legs):
        waited = settle(f"before the {name} leg")
        if i > 0:
            with lock:
                record["legs"][-1]["settled_ned"] = latest["pv"][1:4]
                record["legs"][-1]["t_settled"] = round(now(), 4)
            log_leg(record["legs"][-1])
        event(f"still after {waited:.1f} s: {name} leg")
        with lock:
            start_pv = latest["pv"]
            yaw0 = latest["yaw_deg"]
        t_start = now()
        fly(args.speed * fwd, args.speed * rgt, args.leg_s)
        t_end = now()
        with lock:
            end_pv = latest["pv"]
            yaws = [a[3] for a in record["attitude"] if t_start <= a[0] <= t_end]
        leg = {
            "name": name,
            "forward_m_s": args.speed * fwd,
            "right_m_s": args.speed * rgt,
            "t_start": round(t_start, 4),
            "t_end": round(t_end, 4),
            "start_ned": start_pv[1:4],
            "end_ned": end_pv[1:4],
            "yaw_start_deg": yaw0,
            "yaw_mean_deg": math.degrees(math.atan2(
                sum(math.sin(math.radians(y)) for y in yaws),
                sum(math.cos(math.radians(y)) for y in yaws))) if yaws else yaw0,
        }
        with lock:
            record["legs"].append(leg)

    waited = settle("before offboard stops")
    with lock:
        record["legs"][-1]["settled_ned"] = latest["pv"][1:4]
        record["legs"][-1]["t_settled"] = round(now(), 4)
    log_leg(record["legs"][-1])
    event(f"still after {waited:.1f} s: stopping offboard")
    # HOLD may be reported before stop() returns (the heartbeat can beat the ack).
    record["offboard_stop_called_at"] = round(now(), 4)
    mavsdk_call("offboard stop", offboard.stop)
    record["offboard_stopped_at"] = round(now(), 4)
    event("offboard stopped")
    wait_until(
        "flight mode HOLD after offboard stop", args.mode_timeout,
        lambda: latest["mode"] == FlightMode.HOLD.name,
    )
    t_hold = now()
    record["hold_at"] = round(t_hold, 4)
    end = time.monotonic() + args.hold_s
    while time.monotonic() < end:
        if latest["mode"] != FlightMode.HOLD.name:
            die(f"left HOLD during the hold (now {latest['mode']})")
        time.sleep(0.05)
    record["hold_until"] = round(now(), 4)
    with lock:
        window = [p for p in record["positions"] if t_hold <= p[0] <= record["hold_until"]]
    if not window:
        die("no positions during the hold")
    first = window[0]
    drift = max(math.dist(first[1:4], p[1:4]) for p in window)
    record["hold_drift_m"] = drift
    event(f"hold: {len(window)} positions over {args.hold_s} s, drift {drift:.3f} m")

    for unsubscribe, handle in subscriptions:
        unsubscribe(handle)
    record["ok"] = True
    write_record()
    watchdog.cancel()
    # MAVSDK's threads are torn down by the process exit (atexit destroys the instance).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
