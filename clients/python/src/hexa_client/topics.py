"""Typed topics and the keys built from them, as hexa names them.

Layout: ``hexa/<vehicle>/<topic>`` for data (the Zenoh key expression), and
``hexa/<vehicle>/alive/<node>`` for liveliness tokens. A vehicle id (and a node name) is 1 to
32 characters of ``[A-Za-z0-9_-]``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Generic, TypeVar

from .messages import (
    ControllerTelemetry,
    Health,
    Message,
    ObstacleSet,
    Plan,
    VehicleState,
    VelocityCommand,
)

__all__ = [
    "InvalidName",
    "check_name",
    "Topic",
    "STATE",
    "TRUE_STATE",
    "COMMAND",
    "OBSTACLES",
    "TELEMETRY",
    "HEALTH",
    "PLAN",
    "TOPICS",
    "topic",
    "liveliness_key",
    "liveliness_pattern",
    "node_of_liveliness_key",
    "DEFAULT_VEHICLE",
]

#: The vehicle id hexa's services use when none is given.
DEFAULT_VEHICLE = "hexa1"

_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


class InvalidName(ValueError):
    """A vehicle id or node name outside ``[A-Za-z0-9_-]{1,32}``."""

    def __init__(self, name: object):
        super().__init__(f"invalid name {name!r}: use 1 to 32 characters of [A-Za-z0-9_-]")
        self.name = name


def check_name(name: str) -> str:
    """Returns ``name`` if it is a valid vehicle id or node name, else raises
    :class:`InvalidName`."""
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise InvalidName(name)
    return name


M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A topic: its name and the message type it carries."""

    name: str
    message: type[M]

    def key(self, vehicle: str = DEFAULT_VEHICLE) -> str:
        """``hexa/<vehicle>/<topic>``: the Zenoh key expression."""
        return f"hexa/{check_name(vehicle)}/{self.name}"

    def channel(self, vehicle: str = DEFAULT_VEHICLE) -> str:
        """``/hexa/<vehicle>/<topic>``: the topic's channel in an MCAP log."""
        return "/" + self.key(vehicle)

    def decode(self, payload: bytes | bytearray | memoryview) -> M:
        """Decodes a payload of this topic's message type."""
        return self.message.decode(payload)


STATE: Topic[VehicleState] = Topic("state", VehicleState)
"""The measured state, plant → controller."""
TRUE_STATE: Topic[VehicleState] = Topic("true_state", VehicleState)
"""The true state, plant → logger (metrics)."""
COMMAND: Topic[VelocityCommand] = Topic("command", VelocityCommand)
"""The velocity command, controller → plant."""
OBSTACLES: Topic[ObstacleSet] = Topic("obstacles", ObstacleSet)
"""The obstacles, obstacle sources → controller."""
TELEMETRY: Topic[ControllerTelemetry] = Topic("telemetry", ControllerTelemetry)
"""The NMPC's telemetry, controller → logger."""
HEALTH: Topic[Health] = Topic("health", Health)
"""Heartbeats of every service."""
PLAN: Topic[Plan] = Topic("plan", Plan)
"""The NMPC's predicted positions, controller → viewers and other vehicles."""

#: Every topic, in the order hexa lists them.
TOPICS: tuple[Topic, ...] = (STATE, TRUE_STATE, COMMAND, OBSTACLES, TELEMETRY, HEALTH, PLAN)


def topic(name: str) -> Topic:
    """The topic of a name (``state``, ``true_state``, …); :class:`ValueError` otherwise."""
    for t in TOPICS:
        if t.name == name:
            return t
    known = ", ".join(t.name for t in TOPICS)
    raise ValueError(f"unknown topic {name!r} (known: {known})")


def liveliness_key(vehicle: str, node: str) -> str:
    """``hexa/<vehicle>/alive/<node>``: a node's liveliness token."""
    return f"hexa/{check_name(vehicle)}/alive/{check_name(node)}"


def liveliness_pattern(vehicle: str) -> str:
    """``hexa/<vehicle>/alive/*``: every node of a vehicle."""
    return f"hexa/{check_name(vehicle)}/alive/*"


def node_of_liveliness_key(key: str) -> str | None:
    """The node name at the end of a liveliness key."""
    _, sep, node = key.rpartition("/alive/")
    return node if sep else None
