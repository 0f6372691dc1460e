"""Every hexa message as a dataclass with ``encode()`` and ``decode(bytes)``.

Field order is wire order (the Rust structs' serde order); each field's metadata carries its
wire type, so the layout of a message is written once, here. Code fields (``u32`` on the wire)
hold the :class:`enum.IntEnum` of their codes once decoded; the decoder refuses unknown codes,
as the Rust decoder does.

:class:`ObstacleSet` and :class:`Plan` carry only the entries in use: on the wire a sequence
(varint length, then the entries), at most 64 (:data:`OBSTACLE_CAPACITY`,
:data:`PLAN_CAPACITY`); their Rust structs' ``count`` and ``reserved`` never travel.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

from .wire import (
    SCHEMA_VERSION,
    EncodeError,
    InvalidFieldError,
    MalformedError,
    Reader,
    Tag,
    TagError,
    TrailingBytesError,
    VersionError,
    Writer,
    format_f64,
)

__all__ = [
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
]

#: Obstacles one :class:`ObstacleSet` can carry.
OBSTACLE_CAPACITY = 64
#: Points one :class:`Plan` can carry.
PLAN_CAPACITY = 64


def now_ns() -> int:
    """Wall-clock time in nanoseconds since the Unix epoch (the ``wall_ns`` stamps)."""
    return time.time_ns()


class _Code(enum.IntEnum):
    """A ``u32`` code field's values."""

    @property
    def label(self) -> str:
        """The name as hexa's JSON and logs spell it (kebab-case: ``iteration-limit``)."""
        return self.name.lower().replace("_", "-")


class StateSource(_Code):
    """Where a state comes from (``state.source``)."""

    MEASURED = 0  #: what the sensors report (with noise): what the controller uses
    TRUE = 1  #: the simulator's exact state (logging and metrics only)
    ESTIMATED = 2  #: a filtered estimate


class CommandMode(_Code):
    """What kind of command it is (``command.mode``, ``telemetry.mode``)."""

    TRACKING = 0  #: the first input of a fresh NMPC plan
    FALLBACK = 1  #: the previous plan's next input (the solver failed this tick)
    HOVER = 2  #: zero velocity


class SolveOutcome(_Code):
    """How an NMPC tick ended (``telemetry.outcome``)."""

    CONVERGED = 0
    ITERATION_LIMIT = 1
    TIME_LIMIT = 2
    SOLVER_FAILURE = 3
    STATE_REFUSED = 4


class ServiceKind(_Code):
    """Which service sent a heartbeat (``health.service``)."""

    PLANT_SIM = 0
    OBSTACLE_GEN = 1
    CONTROLLER = 2
    LOGGER = 3
    BRIDGE = 4
    LAUNCHER = 5
    VEHICLE_LINK = 6
    VIEWER = 7  #: the live viewer (Foxglove WebSocket server)


class HealthState(_Code):
    """How a service is (``health.state``)."""

    STARTING = 0
    OK = 1
    DEGRADED = 2
    FAILSAFE = 3
    STOPPING = 4


class VehicleMode(_Code):
    """A vehicle's flight mode as its autopilot reports it (``health.vehicle_mode``)."""

    NONE = 0  #: not a vehicle's health
    UNKNOWN = 1  #: no heartbeat from the autopilot yet
    MANUAL = 2
    HOLD = 3
    OFFBOARD = 4
    TAKEOFF = 5
    LAND = 6
    RETURN_TO_LAUNCH = 7
    OTHER = 8


# --- wire types of fields ------------------------------------------------------------------


class _Wire:
    """How one field travels."""

    def read(self, r: Reader, where: str) -> Any:
        raise NotImplementedError

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        raise NotImplementedError

    def normalize(self, v: Any) -> Any:
        return v

    def to_json(self, v: Any) -> Any:
        return v

    def from_json(self, v: Any, where: str) -> Any:
        return v


class _F64(_Wire):
    def read(self, r: Reader, where: str) -> float:
        return r.f64(where)

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        w.f64(v, where)

    def normalize(self, v: Any) -> Any:
        if isinstance(v, numbers.Real) and not isinstance(v, bool):
            try:
                return float(v)
            except OverflowError:
                return v  # an int beyond the float range: refused when encoded
        return v

    def to_json(self, v: Any) -> Any:
        return v if math.isfinite(v) else None  # as serde_json writes NaN and infinities

    def from_json(self, v: Any, where: str) -> Any:
        if v is None:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{where}: expected a number, found {v!r}")
        return float(v)


class _UInt(_Wire):
    def __init__(self, bits: int):
        self.bits = bits

    def read(self, r: Reader, where: str) -> int:
        return r.varint(where, self.bits)

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        w.varint(v, self.bits, where)

    def to_json(self, v: Any) -> Any:
        return int(v)

    def from_json(self, v: Any, where: str) -> Any:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{where}: expected an integer, found {v!r}")
        return v


class _Array(_Wire):
    """``[T; N]``: N elements, no length."""

    def __init__(self, elem: _Wire, n: int):
        self.elem, self.n = elem, n

    def read(self, r: Reader, where: str) -> tuple:
        return tuple(self.elem.read(r, f"{where}[{i}]") for i in range(self.n))

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        items = _sequence(v, where)
        if len(items) != self.n:
            raise EncodeError(f"{where}: expected {self.n} elements, found {len(items)}")
        for i, x in enumerate(items):
            self.elem.write(w, x, f"{where}[{i}]", check)

    def normalize(self, v: Any) -> Any:
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
            return v
        return tuple(self.elem.normalize(x) for x in v)

    def to_json(self, v: Any) -> Any:
        return [self.elem.to_json(x) for x in v]

    def from_json(self, v: Any, where: str) -> Any:
        if not isinstance(v, list) or len(v) != self.n:
            raise ValueError(f"{where}: expected a list of {self.n}, found {v!r}")
        return tuple(self.elem.from_json(x, f"{where}[{i}]") for i, x in enumerate(v))


class _Seq(_Wire):
    """A sequence: varint length (``usize``: 64 bits), then the elements; at most
    ``capacity`` (a longer one is malformed, as Rust's decoder finds it)."""

    def __init__(self, elem: _Wire, capacity: int):
        self.elem, self.capacity = elem, capacity

    def read(self, r: Reader, where: str) -> list:
        start = r.pos
        n = r.varint(f"{where} length", 64)
        if n > self.capacity:
            raise MalformedError(
                where, f"{n} entries exceed the capacity of {self.capacity}", start
            )
        return [self.elem.read(r, f"{where}[{i}]") for i in range(n)]

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        items = _sequence(v, where)
        if check and len(items) > self.capacity:
            raise EncodeError(
                f"{where}: {len(items)} entries exceed the capacity of {self.capacity}"
            )
        w.varint(len(items), 64, f"{where} length")
        for i, x in enumerate(items):
            self.elem.write(w, x, f"{where}[{i}]", check)

    def normalize(self, v: Any) -> Any:
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
            return v
        return [self.elem.normalize(x) for x in v]

    def to_json(self, v: Any) -> Any:
        return [self.elem.to_json(x) for x in v]

    def from_json(self, v: Any, where: str) -> Any:
        if not isinstance(v, list):
            raise ValueError(f"{where}: expected a list, found {v!r}")
        return [self.elem.from_json(x, f"{where}[{i}]") for i, x in enumerate(v)]


class _Struct(_Wire):
    """A nested struct (its fields in order, nothing around them)."""

    def __init__(self, cls: type):
        self.cls = cls

    def read(self, r: Reader, where: str) -> Any:
        values = {f.name: _wire(f).read(r, f"{where}.{f.name}") for f in _fields(self.cls)}
        return self.cls(**values)

    def write(self, w: Writer, v: Any, where: str, check: bool) -> None:
        if not isinstance(v, self.cls):
            raise EncodeError(f"{where}: expected {self.cls.__name__}, found {type(v).__name__}")
        for f in _fields(self.cls):
            _wire(f).write(w, getattr(v, f.name), f"{where}.{f.name}", check)

    def normalize(self, v: Any) -> Any:
        return v

    def to_json(self, v: Any) -> Any:
        return _to_json(v)

    def from_json(self, v: Any, where: str) -> Any:
        return _from_json(self.cls, v, where)


F64 = _F64()
U32 = _UInt(32)
U64 = _UInt(64)


def _sequence(v: Any, where: str) -> Sequence:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
        raise EncodeError(f"{where}: expected a sequence, found {type(v).__name__}")
    return v


# A field check: the value → why it is out of its domain, or None.
_Check = Callable[[Any], "str | None"]


def _f(
    wire: _Wire,
    default: Any = dataclasses.MISSING,
    *,
    factory: Callable[[], Any] | None = None,
    code: type[_Code] | None = None,
    check: _Check | None = None,
) -> Any:
    meta = {"wire": wire, "code": code, "check": check}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def _fields(cls: type) -> tuple[dataclasses.Field, ...]:
    return dataclasses.fields(cls)


def _wire(f: dataclasses.Field) -> _Wire:
    return f.metadata["wire"]


def _finite_not_negative(v: Any) -> str | None:
    if isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0:
        return None
    shown = format_f64(v) if isinstance(v, float) else repr(v)
    return f"{shown}: must be finite and not negative"


def _finite_points(points: Any) -> str | None:
    for k, p in enumerate(points):
        try:
            finite = all(math.isfinite(c) for c in p)
        except TypeError:
            return f"position {k} is not three numbers"
        if not finite:
            return f"position {k} not finite"
    return None


def _zero_or_one(v: Any) -> str | None:
    return None if v in (0, 1) else f"{v}: must be 0 or 1"


def _normalize(obj: Any) -> None:
    for f in _fields(type(obj)):
        v = getattr(obj, f.name)
        code = f.metadata["code"]
        if code is not None and not isinstance(v, code) and isinstance(v, int):
            try:
                v = code(v)
            except ValueError:
                pass  # an unknown code stays an int: encodable with check=False only
        object.__setattr__(obj, f.name, _wire(f).normalize(v))


def _to_json(obj: Any) -> dict[str, Any]:
    return {f.name: _wire(f).to_json(getattr(obj, f.name)) for f in _fields(type(obj))}


def _from_json(cls: type, d: Any, where: str) -> Any:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected an object, found {d!r}")
    names = [f.name for f in _fields(cls)]
    unknown = sorted(set(d) - set(names))
    missing = [n for n in names if n not in d]
    if unknown or missing:
        raise ValueError(f"{where}: unknown fields {unknown}, missing fields {missing}")
    return cls(**{f.name: _wire(f).from_json(d[f.name], f"{where}.{f.name}") for f in _fields(cls)})


# --- messages ------------------------------------------------------------------------------

M = TypeVar("M", bound="Message")


class Message:
    """What every message provides: its tag and name, ``encode``, ``decode``, ``check``."""

    TAG: ClassVar[Tag]
    NAME: ClassVar[str]

    def __post_init__(self) -> None:
        _normalize(self)

    def encode(self, *, check: bool = True) -> bytes:
        """The wire payload. With ``check`` (the default) a message every decoder would refuse
        (an unknown code, more entries than the capacity, a plan that is not finite) is an
        :class:`EncodeError`; without, it is encoded as it is (for testing receivers)."""
        if check:
            try:
                self.check()
            except InvalidFieldError as e:
                raise EncodeError(f"{self.NAME}: {e}") from e
        w = Writer()
        w.varint(SCHEMA_VERSION, 16, "schema version")
        w.u8(self.TAG, "tag")
        for f in _fields(type(self)):
            _wire(f).write(w, getattr(self, f.name), f"{self.NAME}.{f.name}", check)
        return w.bytes()

    @classmethod
    def decode(cls: type[M], data: bytes | bytearray | memoryview) -> M:
        """Decodes a payload; refuses another version (:class:`VersionError`), another tag
        (:class:`TagError`), bad postcard (:class:`MalformedError`), bytes after the message
        (:class:`TrailingBytesError`) and fields out of their domain
        (:class:`InvalidFieldError`), in that order."""
        r = Reader(data)
        _frame(r, cls)
        return cls._body(r)

    @classmethod
    def _body(cls: type[M], r: Reader) -> M:
        values = {f.name: _wire(f).read(r, f"{cls.NAME}.{f.name}") for f in _fields(cls)}
        if r.remaining():
            raise TrailingBytesError(r.remaining())
        _check_values(cls, values)
        return cls(**values)

    def to_json(self) -> dict[str, Any]:
        """The message as hexa's logs and ``hexa bus echo`` write it in JSON: code fields as
        their numbers, non-finite floats as ``None`` (serde_json's ``null``)."""
        return _to_json(self)

    @classmethod
    def from_json(cls: type[M], d: dict[str, Any]) -> M:
        """A message from its JSON form (:meth:`to_json`; ``None`` reads as NaN); every field
        must be there, and no other."""
        return _from_json(cls, d, cls.NAME)

    def check(self) -> None:
        """The decoder's domain checks on this message; raises :class:`InvalidFieldError`."""
        _check_values(type(self), {f.name: getattr(self, f.name) for f in _fields(type(self))})


def _check_values(cls: type, values: dict[str, Any]) -> None:
    # In field order, which is the order the Rust decoder checks them in.
    for f in _fields(cls):
        v = values[f.name]
        where = f"{cls.NAME}.{f.name}"
        code = f.metadata["code"]
        if code is not None and v not in code._value2member_map_:
            raise InvalidFieldError(where, f"unknown code {v}", v)
        check = f.metadata["check"]
        problem = check(v) if check is not None else None
        if problem is not None:
            raise InvalidFieldError(where, problem, v)


def _frame(r: Reader, cls: type[Message] | None) -> int:
    version = r.varint("schema version", 16)
    if version != SCHEMA_VERSION:
        raise VersionError(version)
    tag = r.u8("tag")
    if cls is None:
        if tag not in MESSAGE_TYPES:
            raise TagError(tag, None, None)
    elif tag != cls.TAG:
        raise TagError(tag, int(cls.TAG), cls.NAME)
    return tag


def _zeros(n: int) -> Callable[[], tuple[float, ...]]:
    return lambda: (0.0,) * n


@dataclass
class VehicleState(Message):
    """``x = [x, y, z, ψ, μ_l, μ_m, μ_n, ω]`` at simulated time ``stamp_s`` (tag 1): position
    [m], yaw [rad], body velocities forward/left/up [m/s], yaw rate [rad/s]."""

    TAG: ClassVar[Tag] = Tag.STATE
    NAME: ClassVar[str] = "state"

    stamp_s: float = _f(F64, 0.0)  #: simulated (or sensor) time [s]
    wall_ns: int = _f(U64, factory=now_ns)  #: wall-clock time of publication [ns]
    seq: int = _f(U64, 0)  #: sequence number, consecutive per publisher
    x: tuple[float, ...] = _f(_Array(F64, 8), factory=_zeros(8))  #: the state
    source: StateSource = _f(U32, StateSource.MEASURED, code=StateSource)
    reserved: int = _f(U32, 0)  #: reserved, zero

    @property
    def position(self) -> tuple[float, float, float]:
        """``[x, y, z]`` [m]."""
        return self.x[0], self.x[1], self.x[2]

    @property
    def yaw(self) -> float:
        """ψ [rad]."""
        return self.x[3]


@dataclass
class VelocityCommand(Message):
    """``u = [μ_l,ref, μ_m,ref, μ_n,ref, ω_ref]`` computed from state ``state_seq`` (tag 2)."""

    TAG: ClassVar[Tag] = Tag.COMMAND
    NAME: ClassVar[str] = "command"

    stamp_s: float = _f(F64, 0.0)  #: simulated time of the state it answers [s]
    wall_ns: int = _f(U64, factory=now_ns)
    seq: int = _f(U64, 0)
    state_seq: int = _f(U64, 0)  #: the state it was computed from
    state_wall_ns: int = _f(U64, 0)  #: when that state was published [ns]
    u: tuple[float, ...] = _f(_Array(F64, 4), factory=_zeros(4))  #: [m/s, m/s, m/s, rad/s]
    mode: CommandMode = _f(U32, CommandMode.TRACKING, code=CommandMode)
    #: who commands: an id the commanding process draws at its start (0: not identified); a
    #: vehicle follows one source at a time
    source: int = _f(U32, 0)


@dataclass
class Obstacle:
    """A sphere of ``radius`` [m] at ``position`` [m] moving with ``velocity`` [m/s]."""

    NAME: ClassVar[str] = "obstacle"

    id: int = _f(U32, 0)  #: identifier, stable across messages
    reserved: int = _f(U32, 0)
    position: tuple[float, ...] = _f(_Array(F64, 3), factory=_zeros(3))
    velocity: tuple[float, ...] = _f(_Array(F64, 3), factory=_zeros(3))
    radius: float = _f(F64, 0.0)

    def __post_init__(self) -> None:
        _normalize(self)

    def is_valid(self) -> bool:
        """Every number finite and the radius not negative (what the controller uses; not a
        decoder check: an invalid obstacle decodes and is left out of the plan)."""
        nums = (*self.position, *self.velocity, self.radius)
        return all(math.isfinite(v) for v in nums) and self.radius >= 0.0


@dataclass
class ObstacleSet(Message):
    """Up to 64 obstacles measured at ``stamp_s`` (tag 3)."""

    TAG: ClassVar[Tag] = Tag.OBSTACLES
    NAME: ClassVar[str] = "obstacles"

    stamp_s: float = _f(F64, 0.0)  #: simulated time of the measurement [s]
    wall_ns: int = _f(U64, factory=now_ns)
    seq: int = _f(U64, 0)
    obstacles: list[Obstacle] = _f(_Seq(_Struct(Obstacle), OBSTACLE_CAPACITY), factory=list)

    @property
    def count(self) -> int:
        """Obstacles in use."""
        return len(self.obstacles)


@dataclass
class ControllerTelemetry(Message):
    """One NMPC tick's outcome and figures (tag 4)."""

    TAG: ClassVar[Tag] = Tag.TELEMETRY
    NAME: ClassVar[str] = "telemetry"

    stamp_s: float = _f(F64, 0.0)
    wall_ns: int = _f(U64, factory=now_ns)
    seq: int = _f(U64, 0)
    state_seq: int = _f(U64, 0)
    solve_time_s: float = _f(F64, 0.0)  #: whole-tick wall time [s]
    cost: float = _f(F64, 0.0)
    max_slack: float = _f(F64, 0.0)  #: largest obstacle slack [m]
    constraint_violation: float = _f(F64, 0.0)  #: largest clearance shortfall of the plan [m]
    min_predicted_clearance: float = _f(F64, 0.0)  #: [m]
    primal_residual: float = _f(F64, 0.0)
    dual_residual: float = _f(F64, 0.0)
    obstacle_age_s: float = _f(F64, 0.0)
    margin_m: float = _f(F64, 0.0)
    outcome: SolveOutcome = _f(U32, SolveOutcome.CONVERGED, code=SolveOutcome)
    mode: CommandMode = _f(U32, CommandMode.TRACKING, code=CommandMode)
    sqp_iterations: int = _f(U32, 0)
    qp_iterations: int = _f(U32, 0)
    qp_failures: int = _f(U32, 0)
    obstacles_considered: int = _f(U32, 0)
    degraded: int = _f(U32, 0)  #: 1 when running degraded (stale obstacles)
    sides_tried: int = _f(U32, 0)
    side_switched: int = _f(U32, 0)
    dead_time_samples: int = _f(U32, 0)


@dataclass
class Health(Message):
    """A service's heartbeat (tag 5)."""

    TAG: ClassVar[Tag] = Tag.HEALTH
    NAME: ClassVar[str] = "health"

    stamp_s: float = _f(F64, 0.0)
    wall_ns: int = _f(U64, factory=now_ns)
    seq: int = _f(U64, 0)
    received: int = _f(U64, 0)  #: messages received on all subscriptions
    malformed: int = _f(U64, 0)  #: messages dropped as malformed
    gaps: int = _f(U64, 0)  #: messages missing by sequence gaps
    published: int = _f(U64, 0)
    loop_latency_samples: int = _f(U64, 0)  #: the plant's control-loop latency samples
    loop_latency_p50_ms: float = _f(F64, 0.0)
    loop_latency_p99_ms: float = _f(F64, 0.0)
    loop_latency_max_ms: float = _f(F64, 0.0)
    loop_latency_mean_ms: float = _f(F64, 0.0)
    service: ServiceKind = _f(U32, ServiceKind.PLANT_SIM, code=ServiceKind)
    state: HealthState = _f(U32, HealthState.STARTING, code=HealthState)
    pid: int = _f(U32, 0)
    vehicle_mode: VehicleMode = _f(U32, VehicleMode.NONE, code=VehicleMode)
    vehicle_armed: int = _f(U32, 0, check=_zero_or_one)  #: 1 when armed, else 0
    command_sources: int = _f(U32, 0)  #: distinct command sources seen (vehicle services)
    refused: int = _f(U64, 0)  #: inputs refused for their values (non-finite, beyond the envelope)
    clamped: int = _f(U64, 0)  #: commands bounded to the envelope (limits, rate limits)
    foreign: int = _f(U64, 0)  #: commands from a source other than the one in control
    readers_given_up: int = _f(U64, 0)  #: subscribers a lossless publisher stopped waiting for


@dataclass
class Plan(Message):
    """The NMPC's predicted positions: point ``k`` at ``stamp_s + k·dt_s`` (tag 6)."""

    TAG: ClassVar[Tag] = Tag.PLAN
    NAME: ClassVar[str] = "plan"

    stamp_s: float = _f(F64, 0.0)  #: simulated time of the state the plan starts from [s]
    wall_ns: int = _f(U64, factory=now_ns)
    seq: int = _f(U64, 0)
    state_seq: int = _f(U64, 0)
    dt_s: float = _f(F64, 0.0, check=_finite_not_negative)  #: time between points [s]
    radius_m: float = _f(F64, 0.0, check=_finite_not_negative)  #: the vehicle's radius [m]
    positions: list[tuple[float, ...]] = _f(
        _Seq(_Array(F64, 3), PLAN_CAPACITY), factory=list, check=_finite_points
    )

    @property
    def count(self) -> int:
        """Points in use."""
        return len(self.positions)


#: Every message type by tag.
MESSAGE_TYPES: dict[int, type[Message]] = {
    int(cls.TAG): cls
    for cls in (VehicleState, VelocityCommand, ObstacleSet, ControllerTelemetry, Health, Plan)
}


def message_type(name: str) -> type[Message]:
    """The message type of a name (``state``, ``command``, ``obstacles``, ``telemetry``,
    ``health``, ``plan``)."""
    for cls in MESSAGE_TYPES.values():
        if cls.NAME == name:
            return cls
    known = ", ".join(c.NAME for c in MESSAGE_TYPES.values())
    raise ValueError(f"unknown message type {name!r} (known: {known})")


def decode_any(data: bytes | bytearray | memoryview) -> Message:
    """Decodes a payload of any message type, chosen by its tag."""
    r = Reader(data)
    tag = _frame(r, None)
    return MESSAGE_TYPES[tag]._body(r)
