"""Typed topics, keys and names."""

import unittest

from hexa_client import (
    COMMAND,
    HEALTH,
    OBSTACLES,
    PLAN,
    STATE,
    TELEMETRY,
    TOPICS,
    TRUE_STATE,
    ControllerTelemetry,
    Health,
    InvalidName,
    ObstacleSet,
    Plan,
    VehicleState,
    VelocityCommand,
    check_name,
    liveliness_key,
    liveliness_pattern,
    topic,
)
from hexa_client.topics import node_of_liveliness_key


class Topics(unittest.TestCase):
    def test_every_topic_with_its_message_type(self):
        self.assertEqual(
            [(t.name, t.message) for t in TOPICS],
            [
                ("state", VehicleState),
                ("true_state", VehicleState),
                ("command", VelocityCommand),
                ("obstacles", ObstacleSet),
                ("telemetry", ControllerTelemetry),
                ("health", Health),
                ("plan", Plan),
            ],
        )
        self.assertEqual(
            (STATE, TRUE_STATE, COMMAND, OBSTACLES, TELEMETRY, HEALTH, PLAN), TOPICS
        )
        for t in TOPICS:
            self.assertIs(topic(t.name), t)
        with self.assertRaises(ValueError):
            topic("State")

    def test_keys_and_channels(self):
        self.assertEqual(TRUE_STATE.key("v-7"), "hexa/v-7/true_state")
        self.assertEqual(COMMAND.channel("v-7"), "/hexa/v-7/command")
        self.assertEqual(STATE.key(), "hexa/hexa1/state")
        self.assertEqual(liveliness_key("v-7", "plant"), "hexa/v-7/alive/plant")
        self.assertEqual(liveliness_pattern("v-7"), "hexa/v-7/alive/*")
        self.assertEqual(node_of_liveliness_key("hexa/v-7/alive/plant"), "plant")
        self.assertIsNone(node_of_liveliness_key("hexa/v-7/state"))
        m = VehicleState(seq=3)
        self.assertEqual(STATE.decode(m.encode()), m)

    def test_vehicle_ids(self):
        for ok in ["a", "hexa1", "V_7-x", "0" * 32, "-", "_"]:
            with self.subTest(ok=ok):
                self.assertEqual(check_name(ok), ok)
        for bad in ["", "0" * 33, "a/b", "a*", "a b", "é", "hexa1\n", "a.b", None, 7]:
            with self.subTest(bad=bad), self.assertRaises(InvalidName):
                check_name(bad)
        with self.assertRaises(InvalidName):
            STATE.key("hexa/1")


if __name__ == "__main__":
    unittest.main()
