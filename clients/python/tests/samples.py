"""Messages for the tests: one of each type with every field set, and random ones."""

import math
import random
import struct

from hexa_client import (
    CommandMode,
    ControllerTelemetry,
    Health,
    HealthState,
    Obstacle,
    ObstacleSet,
    Plan,
    ServiceKind,
    SolveOutcome,
    StateSource,
    VehicleMode,
    VehicleState,
    VelocityCommand,
)
from hexa_client.messages import _F64, _Array, _Seq, _Struct, _UInt, _fields, _wire


def samples():
    """One message of every type, every field different from its default."""
    return [
        VehicleState(
            stamp_s=12.3,
            wall_ns=1_700_000_000_123_456_789,
            seq=123,
            x=(4.18, 1.88, 3.97, 1.05, 0.1, -0.2, 0.3, -0.04),
            source=StateSource.TRUE,
            reserved=0,
        ),
        VelocityCommand(
            stamp_s=12.3,
            wall_ns=1_700_000_000_200_000_000,
            seq=122,
            state_seq=123,
            state_wall_ns=1_700_000_000_123_456_789,
            u=(0.5, -0.25, 0.125, 1.5),
            mode=CommandMode.FALLBACK,
        ),
        ObstacleSet(
            stamp_s=12.3,
            wall_ns=1_700_000_000_150_000_000,
            seq=9,
            obstacles=[
                Obstacle(id=1, position=(7.98, 1.85, 7.33), radius=0.3),
                Obstacle(id=2, position=(-4.2, 7.0, 7.2), velocity=(0.2, 0.0, -0.1), radius=0.15),
            ],
        ),
        ControllerTelemetry(
            stamp_s=12.3,
            wall_ns=1_700_000_000_201_000_000,
            seq=121,
            state_seq=123,
            solve_time_s=0.0021,
            cost=3.25,
            max_slack=0.0,
            constraint_violation=1e-9,
            min_predicted_clearance=1e6,
            primal_residual=2e-5,
            dual_residual=3e-4,
            obstacle_age_s=0.1,
            margin_m=0.05,
            outcome=SolveOutcome.ITERATION_LIMIT,
            mode=CommandMode.TRACKING,
            sqp_iterations=2,
            qp_iterations=21,
            qp_failures=0,
            obstacles_considered=3,
            degraded=0,
            sides_tried=1,
            side_switched=1,
            dead_time_samples=2,
        ),
        Health(
            stamp_s=12.0,
            wall_ns=1_700_000_000_000_000_000,
            seq=12,
            received=1230,
            malformed=4,
            gaps=1,
            published=120,
            loop_latency_samples=118,
            loop_latency_p50_ms=1.3,
            loop_latency_p99_ms=9.25,
            loop_latency_max_ms=38.0,
            loop_latency_mean_ms=2.1,
            service=ServiceKind.VEHICLE_LINK,
            state=HealthState.DEGRADED,
            pid=4242,
            vehicle_mode=VehicleMode.OFFBOARD,
            vehicle_armed=1,
            readers_given_up=1,
        ),
        Plan(
            stamp_s=12.3,
            wall_ns=1_700_000_000_202_000_000,
            seq=121,
            state_seq=123,
            dt_s=0.1,
            radius_m=0.25,
            positions=[(4.18 + 0.1 * k, 1.88 - 0.05 * k, 3.97 + 0.2 * k) for k in range(21)],
        ),
    ]


def _float(rng):
    pick = rng.random()
    if pick < 0.1:
        return rng.choice([0.0, -0.0, 1e-310, -1e308, 5e-324])
    if pick < 0.2:
        return struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0]
    return rng.uniform(-1e3, 1e3)


def _finite_float(rng):
    v = _float(rng)
    return v if math.isfinite(v) else rng.uniform(-1.0, 1.0)


def _value(wire, code, rng, finite):
    if code is not None:
        return rng.choice(list(code))
    if isinstance(wire, _F64):
        return _finite_float(rng) if finite else _float(rng)
    if isinstance(wire, _UInt):
        return rng.choice([0, 1, 127, 128, (1 << wire.bits) - 1, rng.getrandbits(wire.bits)])
    if isinstance(wire, _Array):
        return tuple(_value(wire.elem, None, rng, finite) for _ in range(wire.n))
    if isinstance(wire, _Seq):
        n = rng.choice([0, 1, 2, rng.randrange(wire.capacity + 1), wire.capacity])
        return [_value(wire.elem, None, rng, finite) for _ in range(n)]
    if isinstance(wire, _Struct):
        return random_message(wire.cls, rng)
    raise TypeError(wire)


def random_message(cls, rng: random.Random):
    """A message of ``cls`` with random values in every field's domain (NaN and infinities
    where the decoder allows them)."""
    finite = cls is Plan  # a plan must be finite (and dt_s, radius_m not negative)
    values = {}
    for f in _fields(cls):
        values[f.name] = _value(_wire(f), f.metadata["code"], rng, finite)
    if cls is Plan:
        values["dt_s"] = abs(values["dt_s"])
        values["radius_m"] = abs(values["radius_m"])
    if cls is Health:
        values["vehicle_armed"] = rng.randrange(2)
    return cls(**values)

