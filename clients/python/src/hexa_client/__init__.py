"""hexa-client: talk to hexa's services from Python over Zenoh.

* :mod:`hexa_client.wire` — the frame (``SCHEMA_VERSION``, :class:`Tag`) and the refusals
  (:class:`DecodeError` and its subclasses);
* :mod:`hexa_client.messages` — every message as a dataclass with ``encode()`` and
  ``decode(bytes)``, and the enums of the code fields; pure Python, no Zenoh needed;
* :mod:`hexa_client.topics` — typed topics and the keys ``hexa/<vehicle>/<topic>``;
* :mod:`hexa_client.bus` — ``open_session``, ``subscribe``, ``publish`` over ``eclipse-zenoh``
  (imported on first use, so the codec works without it).

The wire format is specified in hexa's ``docs/wire-format.md``.
"""

from __future__ import annotations

from typing import Any

from .messages import (
    MESSAGE_TYPES,
    OBSTACLE_CAPACITY,
    PLAN_CAPACITY,
    CommandMode,
    ControllerTelemetry,
    Health,
    HealthState,
    Message,
    Obstacle,
    ObstacleSet,
    Plan,
    ServiceKind,
    SolveOutcome,
    StateSource,
    VehicleMode,
    VehicleState,
    VelocityCommand,
    decode_any,
    message_type,
    now_ns,
)
from .topics import (
    COMMAND,
    DEFAULT_VEHICLE,
    HEALTH,
    OBSTACLES,
    PLAN,
    STATE,
    TELEMETRY,
    TOPICS,
    TRUE_STATE,
    InvalidName,
    Topic,
    check_name,
    liveliness_key,
    liveliness_pattern,
    topic,
)
from .wire import (
    SCHEMA_VERSION,
    DecodeError,
    EncodeError,
    InvalidFieldError,
    MalformedError,
    Tag,
    TagError,
    TrailingBytesError,
    VersionError,
)

__version__ = "0.1.0"

# The Zenoh helpers, imported from hexa_client.bus when first asked for.
_BUS = (
    "open_session",
    "subscribe",
    "Subscription",
    "SubscriptionStats",
    "declare_publisher",
    "Publisher",
    "publish",
    "put_bytes",
    "announce",
)


def __getattr__(name: str) -> Any:
    if name == "bus":
        import importlib

        return importlib.import_module(".bus", __name__)
    if name in _BUS:
        from . import bus

        return getattr(bus, name)
    raise AttributeError(f"module 'hexa_client' has no attribute {name!r}")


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
    "OBSTACLE_CAPACITY",
    "PLAN_CAPACITY",
    "StateSource",
    "CommandMode",
    "SolveOutcome",
    "ServiceKind",
    "HealthState",
    "VehicleMode",
    "Message",
    "VehicleState",
    "VelocityCommand",
    "Obstacle",
    "ObstacleSet",
    "ControllerTelemetry",
    "Health",
    "Plan",
    "MESSAGE_TYPES",
    "message_type",
    "decode_any",
    "now_ns",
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
    "DEFAULT_VEHICLE",
    "InvalidName",
    "check_name",
    "liveliness_key",
    "liveliness_pattern",
    *_BUS,
]
