"""The Zenoh helpers on one in-process session (skipped without eclipse-zenoh), and the
examples' --help."""

import pathlib
import queue
import subprocess
import sys
import time
import unittest

from hexa_client import COMMAND, OBSTACLES, SCHEMA_VERSION, STATE, Obstacle, ObstacleSet, VehicleState

try:
    import zenoh  # noqa: F401

    from hexa_client import bus
except ImportError:  # the codec works without Zenoh; these tests need it
    bus = None

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def wait_for(pred, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


@unittest.skipIf(bus is None, "eclipse-zenoh is not installed")
class Bus(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        # No endpoints: a peer alone, which delivers its own publications to its subscribers.
        cls.session = bus.open_session(listen=["tcp/127.0.0.1:0"])

    @classmethod
    def tearDownClass(cls):
        cls.session.close()

    def test_messages_arrive_decoded_in_order_and_bad_payloads_are_counted(self):
        malformed = []
        sub = bus.subscribe(
            self.session, "pyt1", STATE, on_malformed=lambda e, b: malformed.append(e.kind)
        )
        pub = bus.declare_publisher(self.session, "pyt1", STATE)
        self.assertTrue(pub.wait_matching(10.0))
        for i in range(50):
            pub.put(VehicleState(stamp_s=0.1 * i, seq=i))
        pub.put_bytes(bytes([SCHEMA_VERSION + 1, 0x01]))  # another version
        pub.put_bytes(VehicleState(seq=50).encode()[:-1])  # truncated
        pub.put(VehicleState(seq=53))  # 50 (truncated), 51 and 52 missing
        got = [sub.recv(timeout=10.0) for _ in range(51)]
        self.assertEqual([m.seq for m in got], list(range(50)) + [53])
        self.assertTrue(wait_for(lambda: sub.stats().malformed == 2))
        s = sub.stats()
        self.assertEqual((s.received, s.malformed, s.gaps, s.last_seq), (51, 2, 3, 53))
        self.assertEqual(malformed, ["version", "malformed"])
        self.assertEqual(sub.last_error.kind, "malformed")
        self.assertEqual(pub.published, 51)
        pub.close()
        sub.close()

    def test_a_handler_that_raises_is_counted_and_the_subscription_goes_on(self):
        seen = []

        def handler(m):
            seen.append(m.seq)
            if m.seq == 1:
                raise RuntimeError("the handler's own bug")

        sub = bus.subscribe(self.session, "pyt2", COMMAND, handler)
        time.sleep(0.1)
        import logging

        logging.getLogger("hexa_client").disabled = True
        try:
            from hexa_client import VelocityCommand

            for i in range(3):
                bus.publish(self.session, "pyt2", COMMAND, VelocityCommand(seq=i))
            self.assertTrue(wait_for(lambda: len(seen) == 3))
            self.assertTrue(wait_for(lambda: sub.stats().handler_errors == 1))
        finally:
            logging.getLogger("hexa_client").disabled = False
        self.assertEqual(seen, [0, 1, 2])
        sub.close()

    def test_a_queue_as_the_handler(self):
        q = queue.Queue()
        with bus.subscribe(self.session, "pyt3", OBSTACLES, q):
            time.sleep(0.1)
            s = ObstacleSet(seq=4, obstacles=[Obstacle(id=9, radius=0.5)])
            bus.publish(self.session, "pyt3", OBSTACLES, s)
            self.assertEqual(q.get(timeout=10.0), s)

    def test_a_message_of_another_type_is_not_published(self):
        with self.assertRaises(TypeError):
            bus.publish(self.session, "pyt4", STATE, ObstacleSet())

    def test_a_liveliness_token(self):
        token = bus.announce(self.session, "pyt5", "pyclient")
        replies = list(self.session.liveliness().get("hexa/pyt5/alive/*"))
        keys = [str(r.ok.key_expr) for r in replies if r.ok is not None]
        self.assertEqual(keys, ["hexa/pyt5/alive/pyclient"])
        token.undeclare()


@unittest.skipIf(bus is None, "eclipse-zenoh is not installed")
class Examples(unittest.TestCase):
    def test_every_example_answers_help(self):
        for script in sorted(EXAMPLES.glob("*.py")):
            with self.subTest(example=script.name):
                out = subprocess.run(
                    [sys.executable, str(script), "--help"],
                    capture_output=True,
                    text=True,
                    timeout=60,
                )
                self.assertEqual(out.returncode, 0, out.stderr)
                for flag in ("--connect", "--vehicle"):
                    self.assertIn(flag, out.stdout)


if __name__ == "__main__":
    unittest.main()
