"""Every message: round trips, the JSON form, and every refusal rule of the decoder."""

import math
import random
import struct
import unittest

from samples import random_message, samples

from hexa_client import (
    MESSAGE_TYPES,
    OBSTACLE_CAPACITY,
    PLAN_CAPACITY,
    SCHEMA_VERSION,
    CommandMode,
    ControllerTelemetry,
    DecodeError,
    EncodeError,
    Health,
    InvalidFieldError,
    MalformedError,
    Obstacle,
    ObstacleSet,
    Plan,
    StateSource,
    Tag,
    TagError,
    TrailingBytesError,
    VehicleState,
    VelocityCommand,
    VersionError,
    decode_any,
    message_type,
)
from hexa_client.wire import Writer


def frame(version, tag, body=b""):
    w = Writer()
    w.varint(version, 16)
    w.u8(tag)
    return w.bytes() + body


def body(msg):
    """The bytes after the version and the tag."""
    return msg.encode(check=False)[2:]


class RoundTrips(unittest.TestCase):
    def test_every_sample_round_trips(self):
        for m in samples():
            with self.subTest(type=m.NAME):
                b = m.encode()
                self.assertEqual(b[0], SCHEMA_VERSION)
                self.assertEqual(b[1], m.TAG)
                back = type(m).decode(b)
                self.assertEqual(back, m)
                self.assertEqual(back.encode(), b)
                self.assertEqual(decode_any(b), m)

    def test_random_messages_round_trip_bit_for_bit(self):
        rng = random.Random(19)
        for cls in MESSAGE_TYPES.values():
            for i in range(200):
                m = random_message(cls, rng)
                with self.subTest(type=cls.NAME, i=i):
                    b = m.encode()
                    self.assertEqual(cls.decode(b).encode(), b)

    def test_the_tag_and_name_of_every_type(self):
        names = {cls.NAME: int(tag) for tag, cls in MESSAGE_TYPES.items()}
        self.assertEqual(
            names,
            {"state": 1, "command": 2, "obstacles": 3, "telemetry": 4, "health": 5, "plan": 6},
        )
        self.assertEqual({int(t) for t in Tag}, set(MESSAGE_TYPES))
        self.assertIs(message_type("plan"), Plan)
        with self.assertRaises(ValueError):
            message_type("true_state")

    def test_codes_decode_to_their_enums(self):
        s = VehicleState.decode(VehicleState(source=2).encode())
        self.assertIs(s.source, StateSource.ESTIMATED)
        self.assertEqual(s.source.label, "estimated")
        t = ControllerTelemetry.decode(ControllerTelemetry(outcome=3, mode=2).encode())
        self.assertEqual(t.outcome.label, "solver-failure")
        self.assertIs(t.mode, CommandMode.HOVER)

    def test_only_the_entries_in_use_travel(self):
        empty = ObstacleSet(stamp_s=0.0, wall_ns=0, seq=0)
        self.assertEqual(empty.encode().hex(), f"{SCHEMA_VERSION:02x}03" + "00" * 8 + "00" + "00" + "00")
        one = ObstacleSet(stamp_s=0.0, wall_ns=0, seq=0, obstacles=[Obstacle(id=1)])
        self.assertEqual(len(one.encode()), len(empty.encode()) + 2 + 7 * 8)
        self.assertEqual(one.count, 1)
        full = ObstacleSet(obstacles=[Obstacle(id=i) for i in range(OBSTACLE_CAPACITY)])
        self.assertEqual(ObstacleSet.decode(full.encode()).count, OBSTACLE_CAPACITY)
        plan = Plan(positions=[(0.0, 0.0, 0.0)] * PLAN_CAPACITY)
        self.assertEqual(Plan.decode(plan.encode()).count, PLAN_CAPACITY)

    def test_non_finite_values_decode_where_the_decoder_allows_them(self):
        # States, commands and obstacles are checked by the services that use them, not the
        # decoder: a NaN state decodes (and the controller refuses it).
        s = VehicleState(stamp_s=math.nan, x=(math.inf, -math.inf, math.nan, 0, 0, 0, 0, 0))
        back = VehicleState.decode(s.encode())
        self.assertTrue(math.isnan(back.stamp_s))
        self.assertEqual(back.x[:2], (math.inf, -math.inf))
        c = VelocityCommand(u=(math.nan, 0, 0, 0))
        self.assertTrue(math.isnan(VelocityCommand.decode(c.encode()).u[0]))
        o = ObstacleSet(obstacles=[Obstacle(position=(math.nan, 0, 0), radius=-1.0)])
        decoded = ObstacleSet.decode(o.encode()).obstacles[0]
        self.assertFalse(decoded.is_valid())

    def test_json_form_round_trips_and_writes_non_finite_as_null(self):
        for m in samples():
            with self.subTest(type=m.NAME):
                j = m.to_json()
                self.assertEqual(type(m).from_json(j), m)
        j = VehicleState(x=(math.nan,) * 8).to_json()
        self.assertEqual(j["x"], [None] * 8)
        self.assertNotIn("count", ObstacleSet().to_json())
        with self.assertRaises(ValueError):
            VehicleState.from_json({"seq": 1})
        with self.assertRaises(ValueError):
            VehicleState.from_json({**VehicleState().to_json(), "extra": 1})


class Refusals(unittest.TestCase):
    def assertRefused(self, cls, data, kind, field=None):
        with self.assertRaises(DecodeError) as e:
            cls.decode(data)
        self.assertEqual(e.exception.kind, kind, str(e.exception))
        if field is not None:
            self.assertIn(field, str(e.exception))
        return e.exception

    def test_another_schema_version(self):
        for m in samples():
            for version in (0, SCHEMA_VERSION - 1, SCHEMA_VERSION + 1, 300, 0xFFFF):
                with self.subTest(type=m.NAME, version=version):
                    e = self.assertRefused(type(m), frame(version, m.TAG, body(m)), "version")
                    self.assertIsInstance(e, VersionError)
                    self.assertEqual(e.found, version)

    def test_the_version_may_be_a_non_minimal_varint(self):
        m = VehicleState(wall_ns=0)
        data = bytes([0x80 | SCHEMA_VERSION, 0x00]) + m.encode()[1:]
        self.assertEqual(VehicleState.decode(data), m)

    def test_another_message_tag(self):
        for m in samples():
            for tag in range(256):
                if tag == m.TAG:
                    continue
                with self.subTest(type=m.NAME, tag=tag):
                    e = self.assertRefused(type(m), frame(SCHEMA_VERSION, tag, body(m)), "tag")
                    self.assertIsInstance(e, TagError)
                    self.assertEqual((e.found, e.expected, e.name), (tag, m.TAG, m.NAME))
        with self.assertRaises(TagError):
            decode_any(frame(SCHEMA_VERSION, 7, b""))

    def test_every_truncation_is_malformed(self):
        for m in samples():
            b = m.encode()
            for n in range(len(b)):
                with self.subTest(type=m.NAME, length=n):
                    self.assertIsInstance(
                        self.assertRefused(type(m), b[:n], "malformed"), MalformedError
                    )

    def test_trailing_bytes(self):
        for m in samples():
            for extra in (b"\x00", b"\xff" * 10):
                with self.subTest(type=m.NAME, extra=len(extra)):
                    e = self.assertRefused(type(m), m.encode() + extra, "trailing")
                    self.assertIsInstance(e, TrailingBytesError)
                    self.assertEqual(e.count, len(extra))

    def test_garbage(self):
        for data in (b"", b"\x01", b"\xff" * 64, b'{"x": [0, 0, 0]}', bytes(range(256))):
            with self.subTest(data=data[:8]), self.assertRaises(DecodeError):
                VehicleState.decode(data)

    def test_unknown_codes_name_their_field(self):
        cases = [
            (VehicleState(source=3), "state.source"),
            (VelocityCommand(mode=3), "command.mode"),
            (ControllerTelemetry(outcome=5), "telemetry.outcome"),
            (ControllerTelemetry(mode=3), "telemetry.mode"),
            (Health(service=99), "health.service"),
            (Health(state=5), "health.state"),
            (Health(vehicle_mode=9), "health.vehicle_mode"),
            (Health(vehicle_armed=2), "health.vehicle_armed"),
            (VehicleState(source=0xFFFFFFFF), "state.source"),
        ]
        for m, field in cases:
            with self.subTest(field=field):
                e = self.assertRefused(type(m), m.encode(check=False), "invalid", field)
                self.assertIsInstance(e, InvalidFieldError)
                self.assertEqual(e.field, field)
                with self.assertRaises(EncodeError):
                    m.encode()

    def test_counts_beyond_the_capacity_are_malformed(self):
        over = ObstacleSet(obstacles=[Obstacle(id=i) for i in range(OBSTACLE_CAPACITY + 1)])
        self.assertRefused(ObstacleSet, over.encode(check=False), "malformed", "capacity")
        with self.assertRaises(EncodeError):
            over.encode()
        plan = Plan(positions=[(0.0, 0.0, 0.0)] * (PLAN_CAPACITY + 1))
        self.assertRefused(Plan, plan.encode(check=False), "malformed", "capacity")
        # A length claimed beyond the capacity with nothing after it, and one that overflows.
        head = frame(SCHEMA_VERSION, Tag.OBSTACLES, b"\x00" * 10)
        self.assertRefused(ObstacleSet, head + b"\x41", "malformed")
        self.assertRefused(ObstacleSet, head + b"\xff" * 9 + b"\x01", "malformed")
        self.assertRefused(ObstacleSet, head + b"\xff" * 10 + b"\x00", "malformed")

    def test_a_plan_that_is_not_finite(self):
        nan, inf = math.nan, math.inf
        cases = [
            (Plan(dt_s=nan), "plan.dt_s"),
            (Plan(dt_s=inf), "plan.dt_s"),
            (Plan(dt_s=-0.1), "plan.dt_s"),
            (Plan(radius_m=nan), "plan.radius_m"),
            (Plan(radius_m=-inf), "plan.radius_m"),
            (Plan(radius_m=-1e-300), "plan.radius_m"),
            (Plan(positions=[(0, 0, 0), (0, nan, 0)]), "plan.positions"),
            (Plan(positions=[(inf, 0, 0)]), "plan.positions"),
        ]
        for m, field in cases:
            with self.subTest(field=field, m=m):
                e = self.assertRefused(Plan, m.encode(check=False), "invalid", field)
                self.assertEqual(e.field, field)
                with self.assertRaises(EncodeError):
                    m.encode()
        self.assertEqual(Plan.decode(Plan(dt_s=-0.0).encode()).dt_s, 0.0)

    def test_the_order_of_the_checks_is_the_rust_decoders(self):
        nan_plan = Plan(dt_s=math.nan).encode(check=False)
        # version before tag before structure before trailing bytes before field checks
        self.assertRefused(Plan, frame(4, 99, b"\xff"), "version")
        self.assertRefused(Plan, frame(SCHEMA_VERSION, 1, b"\xff"), "tag")
        self.assertRefused(Plan, nan_plan + b"\x00", "trailing")
        self.assertRefused(Plan, nan_plan, "invalid")
        both = Health(service=9, vehicle_armed=5).encode(check=False)
        self.assertRefused(Health, both, "invalid", "health.service")

    def test_reserved_fields_travel_and_are_not_checked(self):
        s = VehicleState(reserved=7)
        self.assertEqual(VehicleState.decode(s.encode()).reserved, 7)
        o = ObstacleSet(obstacles=[Obstacle(reserved=0xFFFFFFFF)])
        self.assertEqual(ObstacleSet.decode(o.encode()).obstacles[0].reserved, 0xFFFFFFFF)

    def test_values_outside_their_type_are_not_encoded(self):
        for m in [
            VehicleState(seq=-1),
            VehicleState(seq=1 << 64),
            VehicleState(x=(0.0,) * 7),
            VehicleState(stamp_s="now"),
            VelocityCommand(u=(0.0,) * 5),
            ObstacleSet(obstacles=[(1, 2, 3)]),
            Plan(positions=[(0.0, 0.0)]),
            Health(pid=1 << 32),
        ]:
            with self.subTest(m=m), self.assertRaises(EncodeError):
                m.encode(check=False)

    def test_f64_bits_survive_inside_messages(self):
        bits = 0x7FF8DEADBEEF0001  # a NaN with a payload
        v = struct.unpack("<d", struct.pack("<Q", bits))[0]
        b = VehicleState(x=(v,) * 8).encode()
        self.assertEqual(VehicleState.decode(b).encode(), b)
        self.assertIn(struct.pack("<Q", bits), b)


if __name__ == "__main__":
    unittest.main()
