"""Golden vectors produced by the Rust encoder (`hexa_msgs::encode`): the Python decoder reads
each back to the same fields, and the Python encoder writes the same bytes.

`golden_vectors.json` is written and checked by the Rust test `tests/python_client.rs`
(`golden_vectors_file_is_what_the_rust_encoder_writes`), so it cannot drift from the Rust side.
"""

import json
import math
import pathlib
import unittest

from hexa_client import SCHEMA_VERSION, decode_any, message_type
from hexa_client.messages import MESSAGE_TYPES

GOLDEN = pathlib.Path(__file__).with_name("golden_vectors.json")


def same_json(a, b):
    """Equal JSON forms, a null matching any non-finite float (serde_json writes them so)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_json(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_json(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b and math.copysign(1, a) == math.copysign(1, b)
    return type(a) is type(b) and a == b


class Golden(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.golden = json.loads(GOLDEN.read_text())

    def test_the_version_and_tags_are_the_rust_sides(self):
        self.assertEqual(self.golden["schema_version"], SCHEMA_VERSION)
        tags = {cls.NAME: tag for tag, cls in MESSAGE_TYPES.items()}
        self.assertEqual(self.golden["tags"], tags)

    def test_every_vector_decodes_to_its_fields_and_encodes_to_its_bytes(self):
        vectors = self.golden["vectors"]
        self.assertEqual({v["type"] for v in vectors}, {c.NAME for c in MESSAGE_TYPES.values()})
        for v in vectors:
            with self.subTest(name=v["name"]):
                data = bytes.fromhex(v["hex"])
                cls = message_type(v["type"])
                m = cls.decode(data)
                self.assertIsInstance(decode_any(data), cls)
                self.assertTrue(
                    same_json(m.to_json(), v["fields"]),
                    f"decoded {m.to_json()}\nexpected {v['fields']}",
                )
                self.assertEqual(m.encode(check=False).hex(), v["hex"])
                if all(math.isfinite(x) for x in _floats(v["fields"])):
                    self.assertEqual(cls.from_json(v["fields"]).encode().hex(), v["hex"])


def _floats(j):
    if isinstance(j, dict):
        for x in j.values():
            yield from _floats(x)
    elif isinstance(j, list):
        for x in j:
            yield from _floats(x)
    elif isinstance(j, float):
        yield j
    elif j is None:
        yield math.nan


if __name__ == "__main__":
    unittest.main()
