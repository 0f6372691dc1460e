#!/usr/bin/env python3
"""An external obstacle source: publish a detected sphere on a vehicle's ``obstacles`` topic,
as a perception stack would, for hexa's controller to avoid.

    python3 obstacle_source.py --connect tcp/127.0.0.1:7447 --position 7.98 1.85 7.33 --radius 0.3

The sphere is at ``--position`` at simulated time 0 and moves at ``--velocity`` (its centre at
time t is position + velocity·t). Detections are stamped on the vehicle's clock: the source
subscribes to the vehicle's ``state`` and stamps each set with the newest state's time
(``--rate`` sets a second), or with ``--per-state`` answers every state with a set stamped
with its time, as hexa's own obstacle-gen does. Run the stack without obstacle-gen (or with a
scenario without obstacles): the controller plans on the newest set it receives.

Prints ``ready: …`` once its publisher has a subscriber (or after ``--wait-matching``), and at
the end ``summary {"published": …, "states": …}``. Stops after ``--count`` sets, or on Ctrl-C
or SIGTERM.
"""

import argparse
import json
import math
import queue
import signal
import sys
import threading

from hexa_client import DEFAULT_VEHICLE, OBSTACLES, STATE, Obstacle, ObstacleSet, bus


def sphere_at(args, t: float) -> Obstacle:
    p = [p0 + v * t for p0, v in zip(args.position, args.velocity)]
    return Obstacle(id=args.id, position=p, velocity=args.velocity, radius=args.radius)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    ap.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint to listen on (repeatable)")
    ap.add_argument("--mode", choices=["peer", "client"], default="peer",
                    help="Zenoh session mode (client: through a router)")
    ap.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="vehicle id (default hexa1)")
    ap.add_argument("--position", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"),
                    help="the sphere's centre at simulated time 0 [m]")
    ap.add_argument("--velocity", type=float, nargs=3, default=[0.0, 0.0, 0.0],
                    metavar=("VX", "VY", "VZ"), help="its velocity [m/s] (default at rest)")
    ap.add_argument("--radius", type=float, default=0.3, help="its radius [m] (default 0.3)")
    ap.add_argument("--id", type=int, default=100, help="its obstacle id (default 100)")
    ap.add_argument("--rate", type=float, default=10.0, metavar="HZ",
                    help="sets per second, stamped with the newest state's time (default 10)")
    ap.add_argument("--per-state", action="store_true",
                    help="answer every state with a set stamped with its time, instead of --rate")
    ap.add_argument("--count", type=int, default=0, help="stop after this many sets (0: never)")
    ap.add_argument("--wait-matching", type=float, default=10.0, metavar="S",
                    help="wait this long for a subscriber before starting (default 10)")
    args = ap.parse_args()
    if not args.rate > 0:
        ap.error("--rate must be positive")

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = bus.open_session(connect=args.connect, listen=args.listen, mode=args.mode)
    states: "queue.Queue" = queue.Queue()
    sub = bus.subscribe(session, args.vehicle, STATE, states)
    pub = bus.declare_publisher(session, args.vehicle, OBSTACLES)
    matched = pub.wait_matching(args.wait_matching)
    print(
        f"ready: publishing on {OBSTACLES.key(args.vehicle)} "
        f"({'a subscriber' if matched else 'no subscriber yet'})",
        flush=True,
    )
    newest = None
    try:
        while not stop.is_set() and (args.count == 0 or pub.published < args.count):
            if args.per_state:
                try:
                    newest = states.get(timeout=0.1)
                except queue.Empty:
                    continue
            else:
                if stop.wait(1.0 / args.rate):
                    break
                while not states.empty():
                    newest = states.get_nowait()
                if newest is None:
                    continue  # no clock yet: the vehicle has not published a state
            t = newest.stamp_s
            if not math.isfinite(t):
                continue  # a state without a usable clock
            pub.put(ObstacleSet(stamp_s=t, seq=pub.published, obstacles=[sphere_at(args, t)]))
    except KeyboardInterrupt:
        pass
    s = sub.stats()
    summary = {"published": pub.published, "states": s.received, "malformed": s.malformed}
    pub.close()
    sub.close()
    session.close()
    print(f"summary {json.dumps(summary)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
