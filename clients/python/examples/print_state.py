#!/usr/bin/env python3
"""Print a vehicle's state messages as they arrive over Zenoh.

    python3 print_state.py --connect tcp/127.0.0.1:7447 --vehicle hexa1
    python3 print_state.py --connect tcp/127.0.0.1:7447 --json --count 100

Prints ``ready: …`` once subscribed, then one line per message (``--json``: the message as
hexa's logs spell it), and at the end ``summary {"received": …, "malformed": …, "gaps": …}``.
Stops after ``--count`` messages, after ``--idle-timeout`` seconds without one, or on Ctrl-C
or SIGTERM.
"""

import argparse
import json
import signal
import sys
import threading
import time

from hexa_client import DEFAULT_VEHICLE, STATE, TRUE_STATE, bus


def line(m) -> str:
    x = m.x
    return (
        f"{m.NAME} seq {m.seq}  t {m.stamp_s:.2f} s  "
        f"pos {x[0]:.3f} {x[1]:.3f} {x[2]:.3f} m  yaw {x[3]:.3f} rad  "
        f"vel {x[4]:.3f} {x[5]:.3f} {x[6]:.3f} m/s  yaw rate {x[7]:.3f} rad/s  "
        f"({m.source.label})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    ap.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint to listen on (repeatable)")
    ap.add_argument("--mode", choices=["peer", "client"], default="peer",
                    help="Zenoh session mode (client: through a router)")
    ap.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="vehicle id (default hexa1)")
    ap.add_argument("--topic", choices=["state", "true_state"], default="state",
                    help="measured state (default) or the simulator's true state")
    ap.add_argument("--count", type=int, default=0, help="stop after this many (0: no limit)")
    ap.add_argument("--idle-timeout", type=float, default=0.0, metavar="S",
                    help="stop after this long without a message (0: never)")
    ap.add_argument("--json", action="store_true", help="JSON lines instead of text")
    args = ap.parse_args()

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    topic = STATE if args.topic == "state" else TRUE_STATE
    session = bus.open_session(connect=args.connect, listen=args.listen, mode=args.mode)
    sub = bus.subscribe(session, args.vehicle, topic)
    print(f"ready: subscribed to {topic.key(args.vehicle)}", flush=True)
    last = time.monotonic()
    n = 0
    try:
        while not stop.is_set() and (args.count == 0 or n < args.count):
            m = sub.recv(timeout=0.1)
            if m is None:
                if args.idle_timeout > 0 and time.monotonic() - last > args.idle_timeout:
                    break
                continue
            last = time.monotonic()
            n += 1
            print(json.dumps(m.to_json()) if args.json else line(m), flush=True)
    except KeyboardInterrupt:
        pass
    s = sub.stats()
    sub.close()
    session.close()
    summary = {"received": s.received, "malformed": s.malformed, "gaps": s.gaps,
               "restarts": s.restarts}
    print(f"summary {json.dumps(summary)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
