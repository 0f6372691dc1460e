"""The postcard primitives: varints (lengths, overflow, over-long, non-minimal), f64 bits."""

import math
import struct
import unittest

from hexa_client.wire import EncodeError, MalformedError, Reader, Writer


def varint(v, bits):
    w = Writer()
    w.varint(v, bits)
    return w.bytes()


def read_varint(data, bits):
    r = Reader(data)
    v = r.varint("v", bits)
    return v, r.remaining()


class Varints(unittest.TestCase):
    def test_known_encodings(self):
        cases = [
            (0, 16, "00"),
            (1, 16, "01"),
            (127, 16, "7f"),
            (128, 16, "8001"),
            (300, 32, "ac02"),
            (16383, 32, "ff7f"),
            (16384, 32, "808001"),
            (0xFFFF, 16, "ffff03"),
            (0xFFFFFFFF, 32, "ffffffff0f"),
            ((1 << 64) - 1, 64, "ffffffffffffffffff01"),
        ]
        for v, bits, hexed in cases:
            with self.subTest(v=v, bits=bits):
                self.assertEqual(varint(v, bits).hex(), hexed)
                self.assertEqual(read_varint(bytes.fromhex(hexed), bits), (v, 0))

    def test_every_width_round_trips_at_its_edges(self):
        for bits in (16, 32, 64):
            top = 1 << bits
            for v in (0, 1, 127, 128, 255, 256, top >> 1, top - 2, top - 1):
                with self.subTest(bits=bits, v=v):
                    self.assertEqual(read_varint(varint(v, bits), bits), (v, 0))

    def test_overflow_of_the_last_byte_is_refused(self):
        for hexed, bits in [
            ("ffff04", 16),  # 2^16
            ("ffff7f", 16),
            ("ffffffff10", 32),  # 2^32
            ("ffffffffffffffffff02", 64),  # 2^64
        ]:
            with self.subTest(hexed=hexed), self.assertRaises(MalformedError) as e:
                Reader(bytes.fromhex(hexed)).varint("the field", bits)
            self.assertIn("the field", str(e.exception))
            self.assertIn("overflows", str(e.exception))

    def test_more_bytes_than_the_width_allows_are_refused(self):
        for hexed, bits in [
            ("80808000", 16),
            ("8080808000", 16),
            ("808080808000", 32),
            ("8080808080808080808000", 64),
        ]:
            with self.subTest(hexed=hexed), self.assertRaises(MalformedError) as e:
                Reader(bytes.fromhex(hexed)).varint("v", bits)
            self.assertIn("longer than", str(e.exception))

    def test_non_minimal_encodings_within_the_width_are_accepted_as_postcard_does(self):
        self.assertEqual(read_varint(bytes.fromhex("8500"), 16), (5, 0))
        self.assertEqual(read_varint(bytes.fromhex("808000"), 16), (0, 0))
        self.assertEqual(read_varint(bytes.fromhex("8080808000"), 32), (0, 0))
        self.assertEqual(read_varint(bytes.fromhex("ff80808000"), 32), (127, 0))
        self.assertEqual(read_varint(bytes.fromhex("80808080808080808000"), 64), (0, 0))

    def test_truncated_varints_are_malformed(self):
        for hexed in ["", "80", "ff", "8080"]:
            with self.subTest(hexed=hexed), self.assertRaises(MalformedError):
                Reader(bytes.fromhex(hexed)).varint("v", 32)

    def test_values_outside_the_type_are_not_encoded(self):
        for v, bits in [(-1, 16), (1 << 16, 16), (1 << 32, 32), (1 << 64, 64), (-5, 64)]:
            with self.subTest(v=v, bits=bits), self.assertRaises(EncodeError):
                varint(v, bits)
        for v in [1.0, "1", None, True]:
            with self.subTest(v=v), self.assertRaises(EncodeError):
                varint(v, 64)


class Bytes(unittest.TestCase):
    def test_u8_is_one_raw_byte(self):
        w = Writer()
        w.u8(255)
        w.u8(0)
        self.assertEqual(w.bytes(), b"\xff\x00")
        r = Reader(b"\xff")
        self.assertEqual(r.u8("tag"), 255)
        with self.assertRaises(MalformedError):
            r.u8("tag")
        with self.assertRaises(EncodeError):
            Writer().u8(256)

    def test_f64_is_eight_little_endian_bytes_and_every_bit_pattern_survives(self):
        w = Writer()
        w.f64(1.0)
        self.assertEqual(w.bytes().hex(), "000000000000f03f")
        patterns = [
            0x0000000000000000,  # +0
            0x8000000000000000,  # -0
            0x0000000000000001,  # smallest subnormal
            0x000FFFFFFFFFFFFF,  # largest subnormal
            0x7FEFFFFFFFFFFFFF,  # largest finite
            0x7FF0000000000000,  # +inf
            0xFFF0000000000000,  # -inf
            0x7FF8000000000000,  # quiet NaN
            0x7FF8000000000001,  # NaN with a payload
            0xFFF8000000000000,  # negative NaN
            0x3FB999999999999A,  # 0.1
        ]
        for bits in patterns:
            with self.subTest(bits=hex(bits)):
                raw = struct.pack("<Q", bits)
                v = Reader(raw).f64("x")
                w = Writer()
                w.f64(v)
                self.assertEqual(w.bytes(), raw)

    def test_truncated_f64_is_malformed(self):
        with self.assertRaises(MalformedError) as e:
            Reader(b"\x00" * 7).f64("state.stamp_s")
        self.assertIn("state.stamp_s", str(e.exception))

    def test_f64_takes_real_numbers_only(self):
        for v in ["1", None, True, [1.0]]:
            with self.subTest(v=v), self.assertRaises(EncodeError):
                Writer().f64(v)
        w = Writer()
        w.f64(3)
        self.assertEqual(Reader(w.bytes()).f64("x"), 3.0)
        self.assertTrue(math.isinf(Reader(struct.pack("<d", math.inf)).f64("x")))

    def test_a_payload_is_bytes(self):
        for data in (b"\x01", bytearray(b"\x01"), memoryview(b"\x01")):
            self.assertEqual(Reader(data).u8("x"), 1)
        with self.assertRaises(TypeError):
            Reader("01")


if __name__ == "__main__":
    unittest.main()
