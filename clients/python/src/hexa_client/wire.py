"""The frame of every hexa payload on Zenoh, and the postcard primitives it is made of.

A payload is the postcard encoding of the tuple ``(SCHEMA_VERSION: u16, tag: u8, message)``:

* unsigned integers wider than a byte (``u16``, ``u32``, ``u64``, and sequence lengths) are
  LEB128 varints: 7 bits a byte, least significant group first, the high bit set on every byte
  but the last; at most ``ceil(bits / 7)`` bytes (3, 5, 10), and the last byte of a
  maximum-length varint may not carry bits beyond the type's width. Non-minimal encodings
  within that length (``0x85 0x00`` for 5) are accepted, as postcard accepts them;
* ``u8`` is one raw byte;
* ``f64`` is 8 bytes, IEEE 754 binary64, little-endian (every bit pattern, NaN included);
* a fixed array ``[T; N]`` is its N elements, no length;
* a sequence is a varint length, then the elements.

This module holds the version and the tags (the one place the Python side defines them), the
exception hierarchy of refusals, and the reader and writer of those primitives. The messages
themselves are in :mod:`hexa_client.messages`.
"""

from __future__ import annotations

import enum
import math
import numbers
import operator
import struct

__all__ = [
    "SCHEMA_VERSION",
    "Tag",
    "DecodeError",
    "VersionError",
    "TagError",
    "MalformedError",
    "TrailingBytesError",
    "InvalidFieldError",
    "EncodeError",
    "Reader",
    "Writer",
    "format_f64",
]

#: The wire schema version; a decoder refuses any other (the Rust side's
#: ``hexa_msgs::SCHEMA_VERSION``).
SCHEMA_VERSION = 7


class Tag(enum.IntEnum):
    """The byte after the version: which message follows (the Rust side's ``Message::TAG``)."""

    STATE = 1
    COMMAND = 2
    OBSTACLES = 3
    TELEMETRY = 4
    HEALTH = 5
    PLAN = 6


class DecodeError(ValueError):
    """Bytes were refused. ``kind`` names the reason as the Rust ``DecodeError`` variant does
    (``version``, ``tag``, ``malformed``, ``trailing``, ``invalid``)."""

    kind = "decode"


class VersionError(DecodeError):
    """Another schema version."""

    kind = "version"

    def __init__(self, found: int, expected: int = SCHEMA_VERSION):
        super().__init__(f"schema version {found}, expected {expected}")
        self.found = found
        self.expected = expected


class TagError(DecodeError):
    """Another message type (``expected`` is ``None`` when any known tag would do)."""

    kind = "tag"

    def __init__(self, found: int, expected: int | None, name: str | None):
        if expected is None:
            msg = f"message tag {found}, expected one of {[int(t) for t in Tag]}"
        else:
            msg = f"message tag {found}, expected {expected} ({name})"
        super().__init__(msg)
        self.found = found
        self.expected = expected
        self.name = name


class MalformedError(DecodeError):
    """Not a valid postcard encoding of the message: truncated, a bad varint, a sequence
    longer than its capacity. ``field`` names where it went wrong, ``offset`` the byte."""

    kind = "malformed"

    def __init__(self, field: str, reason: str, offset: int):
        super().__init__(f"malformed payload: {field}: {reason} (at byte {offset})")
        self.field = field
        self.reason = reason
        self.offset = offset


class TrailingBytesError(DecodeError):
    """Bytes after the message."""

    kind = "trailing"

    def __init__(self, count: int):
        super().__init__(f"{count} trailing bytes")
        self.count = count


class InvalidFieldError(DecodeError):
    """A well-formed message with a field out of its domain (an unknown code, a plan that is
    not finite, ``health.vehicle_armed`` above 1)."""

    kind = "invalid"

    def __init__(self, field: str, reason: str, value: object):
        super().__init__(f"invalid field: {field}: {reason}")
        self.field = field
        self.reason = reason
        self.value = value


class EncodeError(ValueError):
    """A message that cannot be put on the wire (a value outside its type, a wrong array
    length), or, when encoding with checks, that every decoder would refuse."""


def format_f64(v: float) -> str:
    """A float as Rust prints it in error messages (``NaN``, ``inf``, ``-inf``, else repr)."""
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


_F64 = struct.Struct("<d")


def _varint_limits(bits: int) -> tuple[int, int]:
    """(most bytes, largest value of the last byte of a maximum-length varint)."""
    max_bytes = (bits + 6) // 7
    return max_bytes, (1 << (bits % 7)) - 1


_LIMITS = {bits: _varint_limits(bits) for bits in (16, 32, 64)}


class Reader:
    """Reads postcard primitives from a payload; every failure is a :class:`MalformedError`
    naming the field."""

    __slots__ = ("_data", "pos")

    def __init__(self, data: bytes | bytearray | memoryview):
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"a payload is bytes, not {type(data).__name__}")
        self._data = bytes(data)
        self.pos = 0

    def remaining(self) -> int:
        """Bytes not read yet."""
        return len(self._data) - self.pos

    def u8(self, field: str) -> int:
        """One raw byte."""
        if self.pos >= len(self._data):
            raise MalformedError(field, "truncated: expected 1 byte, found none", self.pos)
        b = self._data[self.pos]
        self.pos += 1
        return b

    def varint(self, field: str, bits: int) -> int:
        """An unsigned LEB128 varint of a ``bits``-wide integer (16, 32 or 64)."""
        max_bytes, last_max = _LIMITS[bits]
        start = self.pos
        out = 0
        for i in range(max_bytes):
            if self.pos >= len(self._data):
                raise MalformedError(field, f"truncated varint (u{bits})", start)
            b = self._data[self.pos]
            self.pos += 1
            out |= (b & 0x7F) << (7 * i)
            if b & 0x80 == 0:
                if i == max_bytes - 1 and b > last_max:
                    raise MalformedError(field, f"varint overflows u{bits}", start)
                return out
        raise MalformedError(field, f"varint longer than {max_bytes} bytes (u{bits})", start)

    def f64(self, field: str) -> float:
        """8 bytes, little-endian binary64."""
        end = self.pos + 8
        if end > len(self._data):
            raise MalformedError(
                field, f"truncated: expected 8 bytes, found {self.remaining()}", self.pos
            )
        (v,) = _F64.unpack_from(self._data, self.pos)
        self.pos = end
        return v


class Writer:
    """Writes postcard primitives; a value outside its type is an :class:`EncodeError`."""

    __slots__ = ("_out",)

    def __init__(self) -> None:
        self._out = bytearray()

    def bytes(self) -> bytes:
        """What was written."""
        return bytes(self._out)

    def raw(self, data: bytes) -> None:
        """Bytes as they are (for hand-made payloads)."""
        self._out += data

    def u8(self, v: int, field: str = "u8") -> None:
        """One raw byte."""
        self._out.append(_int_in_range(v, 8, field))

    def varint(self, v: int, bits: int, field: str = "varint") -> None:
        """The minimal LEB128 varint of a ``bits``-wide unsigned integer."""
        v = _int_in_range(v, bits, field)
        while v >= 0x80:
            self._out.append((v & 0x7F) | 0x80)
            v >>= 7
        self._out.append(v)

    def f64(self, v: float, field: str = "f64") -> None:
        """8 bytes, little-endian binary64."""
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise EncodeError(f"{field}: expected a number, found {type(v).__name__}")
        try:
            self._out += _F64.pack(float(v))
        except OverflowError as e:  # an int beyond the float range
            raise EncodeError(f"{field}: {e}") from None


def _int_in_range(v: int, bits: int, field: str) -> int:
    if isinstance(v, bool):
        raise EncodeError(f"{field}: expected an integer, found bool")
    try:
        n = operator.index(v)  # int, IntEnum, numpy integers; not float
    except TypeError:
        raise EncodeError(f"{field}: expected an integer, found {type(v).__name__}") from None
    if not 0 <= n < (1 << bits):
        raise EncodeError(f"{field}: {n} is outside u{bits} (0..{(1 << bits) - 1})")
    return n
