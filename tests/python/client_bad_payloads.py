"""Bad payloads made with the Python client (hexa_client), each with the refusal its decoder
gives, for `tests/python_client.rs`.

Imported by `client_crosscheck.py` (the Rust decoder must refuse each the same way); run as a
script it publishes them on every topic of a vehicle through Zenoh, after its publishers see
a subscriber, and writes what it sent as JSON to --out:

    {"sent": {"state": ["malformed", "version", …], "command": […], …}}

so the test can check that hexa's services count every one as malformed.
"""

import argparse
import json
import math
import sys
import time

from hexa_client import (
    OBSTACLE_CAPACITY,
    PLAN_CAPACITY,
    SCHEMA_VERSION,
    TOPICS,
    ControllerTelemetry,
    DecodeError,
    Health,
    Obstacle,
    ObstacleSet,
    Plan,
    Tag,
    VehicleState,
    VelocityCommand,
)

# A valid message of each type (the topic's message type), for the generic corruptions.
VALID = {
    "state": VehicleState(stamp_s=1.0, seq=1, x=(4.18, 1.88, 3.97, 1.05, 0, 0, 0, 0)),
    "command": VelocityCommand(stamp_s=1.0, seq=1, state_seq=1, u=(0.1, 0, 0, 0)),
    "obstacles": ObstacleSet(stamp_s=1.0, seq=1, obstacles=[Obstacle(id=1, radius=0.2)]),
    "telemetry": ControllerTelemetry(stamp_s=1.0, seq=1),
    "health": Health(stamp_s=1.0, seq=1, pid=1),
    "plan": Plan(stamp_s=1.0, seq=1, dt_s=0.1, positions=[(0.0, 0.0, 7.0)]),
}


def generic(valid):
    """Corruptions of a valid payload: no decoder of any message accepts them."""
    good = valid.encode()
    other_tag = Tag.COMMAND if valid.TAG != Tag.COMMAND else Tag.STATE
    return [
        ("empty", b""),
        ("garbage", b"\xff" * 16),
        ("text", b'{"x": [0, 0, 0]}'),
        ("another schema version", bytes([SCHEMA_VERSION + 1]) + good[1:]),
        ("another message's tag", good[:1] + bytes([other_tag]) + good[2:]),
        ("truncated by one", good[:-1]),
        ("truncated to half", good[: len(good) // 2]),
        ("one trailing byte", good + b"\x00"),
    ]


def specific(name):
    """Well-formed postcard a decoder refuses for this message type's own rules."""
    nan = math.nan
    over_obstacles = ObstacleSet(obstacles=[Obstacle(id=i) for i in range(OBSTACLE_CAPACITY + 1)])
    cases = {
        "state": [("unknown source", VehicleState(source=99))],
        "command": [("unknown mode", VelocityCommand(mode=7))],
        "obstacles": [("65 obstacles", over_obstacles)],
        "telemetry": [
            ("unknown outcome", ControllerTelemetry(outcome=9)),
            ("unknown mode", ControllerTelemetry(mode=3)),
        ],
        "health": [
            ("unknown service", Health(service=70)),
            ("vehicle_armed 2", Health(vehicle_armed=2)),
        ],
        "plan": [
            ("NaN dt_s", Plan(dt_s=nan, positions=[(0.0, 0.0, 7.0)])),
            ("negative radius", Plan(dt_s=0.1, radius_m=-1.0)),
            ("NaN position", Plan(dt_s=0.1, positions=[(0.0, 0.0, 7.0), (nan, 0.0, 7.0)])),
            ("65 points", Plan(dt_s=0.1, positions=[(0.0, 0.0, 7.0)] * (PLAN_CAPACITY + 1))),
        ],
    }
    return [(what, m.encode(check=False)) for what, m in cases[name]]


def bad_payloads(message_name):
    """(what, bytes, kind) for one message type; the kind is what hexa_client's decoder says,
    and it always refuses."""
    valid = VALID[message_name]
    out = []
    for what, data in generic(valid) + specific(message_name):
        try:
            type(valid).decode(data)
        except DecodeError as e:
            out.append((what, data, e.kind))
            continue
        raise AssertionError(f"{message_name}: {what} was accepted")
    return out


def main() -> int:
    from hexa_client import bus

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", default=[], required=True)
    ap.add_argument("--mode", choices=["peer", "client"], default="client")
    ap.add_argument("--vehicle", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--wait-matching", type=float, default=30.0)
    args = ap.parse_args()
    session = bus.open_session(connect=args.connect, mode=args.mode)
    sent = {}
    pubs = []
    for topic in TOPICS:
        pub = bus.declare_publisher(session, args.vehicle, topic)
        if not pub.wait_matching(args.wait_matching):
            print(f"no subscriber on {pub.key}", file=sys.stderr)
            return 1
        kinds = []
        for _what, data, kind in bad_payloads(topic.message.NAME):
            pub.put_bytes(data)
            kinds.append(kind)
        sent[topic.name] = kinds
        pubs.append(pub)
    with open(args.out, "w") as f:
        json.dump({"sent": sent}, f)
    time.sleep(1.0)  # what is queued leaves before the session closes
    for pub in pubs:
        pub.close()
    session.close()
    print(f"sent {sum(len(k) for k in sent.values())} bad payloads", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
