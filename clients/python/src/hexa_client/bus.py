"""Zenoh helpers over the official ``eclipse-zenoh`` package: open a session the way hexa's
services open theirs, subscribe to a topic and get decoded messages, publish messages.

Publications use what hexa's own publishers use: reliable, blocking congestion control, real-time
priority, express (not batched). A subscription never raises out of Zenoh's callback: bytes
that do not decode are counted as malformed (and handed to ``on_malformed`` if given), and an
exception in the caller's handler is counted and logged.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import zenoh

from .messages import Health, Message, VelocityCommand
from .topics import Topic, liveliness_key
from .wire import DecodeError

__all__ = [
    "open_session",
    "subscribe",
    "Subscription",
    "SubscriptionStats",
    "declare_publisher",
    "Publisher",
    "publish",
    "put_bytes",
    "announce",
]

log = logging.getLogger("hexa_client")

M = TypeVar("M", bound=Message)

_MODES = ("peer", "client", "router")


def _insert(cfg: zenoh.Config, key: str, value: Any) -> None:
    cfg.insert_json5(key, json.dumps(value))


def open_session(
    connect: Iterable[str] = (),
    listen: Iterable[str] = (),
    mode: str = "peer",
    *,
    multicast: bool = False,
    config_file: str | None = None,
    lease_ms: int | None = None,
) -> zenoh.Session:
    """Opens a Zenoh session as hexa's services do: the configuration file (if any), then the
    mode, the endpoints to listen on and to connect to (``tcp/127.0.0.1:7447``), multicast
    scouting off unless asked (it is unreliable in containers), and the link lease."""
    if mode not in _MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(_MODES)}")
    cfg = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    _insert(cfg, "mode", mode)
    listen, connect = list(listen), list(connect)
    if listen:
        _insert(cfg, "listen/endpoints", listen)
    if connect:
        _insert(cfg, "connect/endpoints", connect)
    _insert(cfg, "scouting/multicast/enabled", bool(multicast))
    if lease_ms is not None:
        _insert(cfg, "transport/link/tx/lease", int(lease_ms))
    return zenoh.open(cfg)


@dataclass(frozen=True)
class SubscriptionStats:
    """A subscription's counters, as hexa's services count theirs."""

    received: int = 0  #: messages decoded and handed to the handler
    malformed: int = 0  #: payloads refused by the decoder
    gaps: int = 0  #: messages missing by sequence number
    restarts: int = 0  #: sequence numbers that went backwards (a publisher restarted)
    last_seq: int | None = None  #: the last sequence number seen (of any publisher)
    handler_errors: int = 0  #: exceptions raised by the handler (caught and logged)
    publishers: int = 0  #: distinct publishers seen
    #: ``(publisher, last seq)`` of the most recent publishers (gaps are per publisher)
    last_by_publisher: tuple[tuple[int, int], ...] = ()


#: How many publishers of one topic a subscription remembers (as ``hexa_bus``).
PUBLISHERS_TRACKED = 16


def _publisher(msg: object) -> int:
    """Who published ``msg`` where a topic can have several (``Message::publisher`` in Rust):
    a command's source, a heartbeat's service and process; 0 otherwise."""
    if isinstance(msg, VelocityCommand):
        return int(msg.source)
    if isinstance(msg, Health):
        return (int(msg.service) << 32) | int(msg.pid)
    return 0


class Subscription(Generic[M]):
    """A live subscription (see :func:`subscribe`). Without a handler, messages wait in a
    queue: :meth:`recv` them or iterate."""

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        topic: Topic[M],
        handler: Callable[[M], Any] | Any | None,
        on_malformed: Callable[[DecodeError, bytes], Any] | None,
    ):
        self.key = key
        self.topic = topic
        self._lock = threading.Lock()
        self._stats = SubscriptionStats()
        self._last_error: DecodeError | None = None
        self._queue: queue.Queue | None = None
        if handler is None:
            self._queue = queue.Queue()
            self._deliver = self._queue.put
        elif hasattr(handler, "put_nowait"):
            self._deliver = handler.put_nowait  # a full queue: counted as a handler error
        elif hasattr(handler, "put"):
            self._deliver = handler.put
        elif callable(handler):
            self._deliver = handler
        else:
            raise TypeError("handler: a callable, a queue (with put) or None")
        self._on_malformed = on_malformed
        self._sub = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # Runs on a Zenoh thread: nothing may escape.
        try:
            payload = sample.payload.to_bytes()
            try:
                msg = self.topic.message.decode(payload)
            except DecodeError as e:
                with self._lock:
                    s = self._stats
                    self._stats = dataclasses.replace(s, malformed=s.malformed + 1)
                    self._last_error = e
                if self._on_malformed is not None:
                    self._on_malformed(e, payload)
                return
            with self._lock:
                self._stats = _count(self._stats, _publisher(msg), msg.seq)
            self._deliver(msg)
        except Exception:  # noqa: BLE001 - the handler's error must not reach Zenoh
            with self._lock:
                s = self._stats
                self._stats = dataclasses.replace(s, handler_errors=s.handler_errors + 1)
            log.exception("hexa_client: the handler of %s raised", self.key)

    def stats(self) -> SubscriptionStats:
        """The counters now."""
        with self._lock:
            return self._stats

    @property
    def last_error(self) -> DecodeError | None:
        """Why the last malformed payload was refused."""
        with self._lock:
            return self._last_error

    def recv(self, timeout: float | None = None) -> M | None:
        """The next message (without a handler), waiting up to ``timeout`` seconds; ``None``
        when none came."""
        if self._queue is None:
            raise RuntimeError("this subscription hands its messages to its handler")
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def __iter__(self):
        while True:
            m = self.recv()
            if m is not None:
                yield m

    def close(self) -> None:
        """Undeclares the subscription."""
        self._sub.undeclare()

    def __enter__(self) -> Subscription[M]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _count(s: SubscriptionStats, publisher: int, seq: int) -> SubscriptionStats:
    gaps, restarts, publishers = s.gaps, s.restarts, s.publishers
    known = dict(s.last_by_publisher)
    last = known.pop(publisher, None)
    if last is None:
        publishers += 1
        if len(known) >= PUBLISHERS_TRACKED:
            known.pop(next(iter(known)))
    elif seq == last + 1:
        pass
    elif seq > last:
        gaps += seq - last - 1
    else:
        restarts += 1
    known[publisher] = seq
    return dataclasses.replace(
        s,
        received=s.received + 1,
        gaps=gaps,
        restarts=restarts,
        last_seq=seq,
        publishers=publishers,
        last_by_publisher=tuple(known.items()),
    )


def subscribe(
    session: zenoh.Session,
    vehicle: str,
    topic: Topic[M],
    handler: Callable[[M], Any] | Any | None = None,
    *,
    on_malformed: Callable[[DecodeError, bytes], Any] | None = None,
) -> Subscription[M]:
    """Subscribes to ``hexa/<vehicle>/<topic>``. Each payload is decoded as the topic's
    message; a message goes to ``handler`` (a callable, or anything with ``put`` such as a
    :class:`queue.Queue`; ``None`` keeps them for :meth:`Subscription.recv`), a payload that
    does not decode is counted (and passed with its error to ``on_malformed``). The handler
    runs on a Zenoh thread."""
    return Subscription(session, topic.key(vehicle), topic, handler, on_malformed)


class Publisher(Generic[M]):
    """A declared publisher of one topic (see :func:`declare_publisher`)."""

    def __init__(self, session: zenoh.Session, key: str, topic: Topic[M]):
        self.key = key
        self.topic = topic
        self.published = 0
        self._pub = session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
            express=True,
        )

    def put(self, msg: M) -> None:
        """Encodes and publishes a message (refused if every decoder would refuse it)."""
        if not isinstance(msg, self.topic.message):
            raise TypeError(
                f"topic {self.topic.name} carries {self.topic.message.__name__}, "
                f"not {type(msg).__name__}"
            )
        self._pub.put(msg.encode())
        self.published += 1

    def put_bytes(self, payload: bytes) -> None:
        """Publishes bytes as they are (for testing receivers with bad payloads)."""
        self._pub.put(bytes(payload))

    def matching(self) -> bool:
        """Whether any subscriber matches this publisher's key now."""
        return bool(self._pub.matching_status)

    def wait_matching(self, timeout: float) -> bool:
        """Waits up to ``timeout`` seconds for a matching subscriber; whether one came."""
        deadline = time.monotonic() + timeout
        while not self.matching():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self) -> None:
        """Undeclares the publisher."""
        self._pub.undeclare()

    def __enter__(self) -> Publisher[M]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def declare_publisher(session: zenoh.Session, vehicle: str, topic: Topic[M]) -> Publisher[M]:
    """A publisher of ``hexa/<vehicle>/<topic>`` with hexa's settings (reliable, blocking,
    real-time priority, express)."""
    return Publisher(session, topic.key(vehicle), topic)


def publish(session: zenoh.Session, vehicle: str, topic: Topic[M], msg: M) -> None:
    """Publishes one message on ``hexa/<vehicle>/<topic>`` (for a stream, declare a
    :class:`Publisher` once)."""
    if not isinstance(msg, topic.message):
        raise TypeError(
            f"topic {topic.name} carries {topic.message.__name__}, not {type(msg).__name__}"
        )
    put_bytes(session, topic.key(vehicle), msg.encode())


def put_bytes(session: zenoh.Session, key: str, payload: bytes) -> None:
    """Puts bytes as they are on a key, with hexa's publication settings."""
    session.put(
        key,
        bytes(payload),
        congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.REAL_TIME,
        express=True,
    )


def announce(session: zenoh.Session, vehicle: str, node: str) -> zenoh.LivelinessToken:
    """Declares the liveliness token ``hexa/<vehicle>/alive/<node>``, so hexa's peers see this
    client come and go (keep the token; it is withdrawn when undeclared or the session ends)."""
    return session.liveliness().declare_token(liveliness_key(vehicle, node))
