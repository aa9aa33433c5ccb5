"""In-memory links with seeded impairment (delay, jitter, loss) for fast, deterministic runs.

A :class:`MemoryPipe` joins a ground-station end and a vehicle end. Each direction has its own
:class:`LinkImpairment`; times come from a ``clock`` callable returning *simulated* seconds, so a
lock-step runner decides when bytes arrive by advancing its clock.

Ordering choice (documented, deliberate): each datagram's arrival time is
``send_time + delay_s + jitter`` with ``jitter`` drawn uniformly from ``[0, jitter_s]``, and a
datagram never arrives before the one sent just before it on the same direction
(``arrival = max(arrival, previous_arrival)``). That is what a single Wi-Fi/serial hop does: the
queue is FIFO, jitter bunches datagrams together but does not reorder them. Reordering is therefore
*not* modelled; loss is independent per datagram (Bernoulli ``loss``).

Each ``send()`` call is one datagram (it may hold several MAVLink frames); loss drops the whole
datagram, like UDP.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

Clock = Callable[[], float]

#: Arrival times within 1 ns of the clock count as "now" (float noise of summed step times).
_TIME_EPS_S = 1e-9


class Transport(Protocol):
    """Bytes in, bytes out (see docs/ARCHITECTURE.md, "Transports")."""

    def send(self, data: bytes) -> None: ...

    def recv(self) -> list[bytes]: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class LinkImpairment:
    """One direction's impairment.

    delay_s: fixed one-way latency, seconds (>= 0).
    jitter_s: extra latency drawn uniformly from [0, jitter_s] per datagram, seconds (>= 0);
        FIFO order is kept (see module docstring).
    loss: probability 0..1 that a datagram is dropped.
    seed: seed of this direction's numpy Generator (deterministic drops and jitter).
    """

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"LinkImpairment.{name} must be a finite number >= 0 (got {value!r})")
        if not (isinstance(self.loss, (int, float)) and 0.0 <= self.loss <= 1.0):
            raise ValueError(f"LinkImpairment.loss must be within 0..1 (got {self.loss!r})")

    @property
    def is_ideal(self) -> bool:
        return self.delay_s == 0.0 and self.jitter_s == 0.0 and self.loss == 0.0


#: The rig of the paper: 40 ms Wi-Fi setpoints ground station -> vehicle, ~0 back (mocap pose).
DEFAULT_UPLINK = LinkImpairment(delay_s=0.040)
DEFAULT_DOWNLINK = LinkImpairment(delay_s=0.0)


class ImpairedQueue:
    """A one-direction FIFO applying a LinkImpairment against a clock."""

    def __init__(self, clock: Clock, impairment: LinkImpairment) -> None:
        self._clock = clock
        self.impairment = impairment
        self._rng = np.random.default_rng(impairment.seed)
        self._queue: deque[tuple[float, bytes]] = deque()
        self._last_arrival = -math.inf
        #: optional ``f(arrival) -> arrival``: a lock-step runner's model of how the receiving
        #: process takes the datagram in (e.g. the real-time sim's wake-up and physics grid)
        self.arrival_model: Callable[[float], float] | None = None
        self.sent = 0
        self.dropped = 0
        self.delivered = 0

    def push(self, data: bytes) -> None:
        """Accept one datagram at the current clock time."""
        self.sent += 1
        imp = self.impairment
        if imp.loss > 0.0 and self._rng.random() < imp.loss:
            self.dropped += 1
            return
        arrival = self._clock() + imp.delay_s
        if imp.jitter_s > 0.0:
            arrival += imp.jitter_s * self._rng.random()
        if self.arrival_model is not None:
            arrival = self.arrival_model(arrival)
        arrival = max(arrival, self._last_arrival)  # FIFO: no reordering
        self._last_arrival = arrival
        # bytes (and plant_sim.udp.Datagram, which keeps its sender) are immutable: no copy needed
        self._queue.append((arrival, data if isinstance(data, bytes) else bytes(data)))

    def pop_due(self) -> list[bytes]:
        """All datagrams whose arrival time is <= now, in order."""
        q = self._queue
        if not q:
            return []
        now = self._clock() + _TIME_EPS_S
        out: list[bytes] = []
        while q and q[0][0] <= now:
            out.append(q.popleft()[1])
        self.delivered += len(out)
        return out

    def next_due(self) -> float | None:
        """Arrival time (clock seconds) of the next queued datagram, or None if empty."""
        return self._queue[0][0] if self._queue else None

    def in_flight(self) -> Iterator[tuple[float, bytes]]:
        """(arrival time, datagram) of everything still queued, in arrival order (read-only)."""
        return iter(self._queue)

    def __len__(self) -> int:
        return len(self._queue)

    def clear(self) -> None:
        self._queue.clear()


class PipeEnd:
    """One end of a MemoryPipe; a Transport.

    ``arrivals_predictable``: nothing arrives except at :meth:`next_due` (the peer only sends
    between lock-step runs), so a runner need not poll this end on a fixed period.
    """

    arrivals_predictable = True

    def __init__(self, outgoing: ImpairedQueue, incoming: ImpairedQueue, name: str) -> None:
        self._out = outgoing
        self._in = incoming
        self.name = name
        self.closed = False

    def send(self, data: bytes) -> None:
        """Send one datagram (silently dropped after close, like a UDP socket to nowhere)."""
        if self.closed or not data:
            return
        self._out.push(data)

    def recv(self) -> list[bytes]:
        """Every datagram that has arrived by now (non-blocking)."""
        if self.closed:
            return []
        return self._in.pop_due()

    def next_due(self) -> float | None:
        """Clock time at which the next datagram for *this* end arrives, or None."""
        return None if self.closed else self._in.next_due()

    def set_arrival_model(self, model: Callable[[float], float] | None) -> None:
        """Model how the peer takes in what *this* end sends (see ``ImpairedQueue.arrival_model``)."""
        self._out.arrival_model = model

    def next_arrival(self, predicate: Callable[[bytes], bool]) -> float | None:
        """Arrival time of the first datagram still in flight to *this* end for which
        ``predicate(data)`` is true (e.g. "carries a position sample"), or None. Read-only: a
        lock-step runner uses it to wake its ground station on the arrival of a pose."""
        if self.closed:
            return None
        for arrival, data in self._in.in_flight():
            if predicate(data):
                return arrival
        return None

    def close(self) -> None:
        self.closed = True
        self._in.clear()

    @property
    def stats(self) -> dict[str, int]:
        """Counters of the outgoing direction: sent, dropped, delivered."""
        return {"sent": self._out.sent, "dropped": self._out.dropped, "delivered": self._out.delivered}


@dataclass
class MemoryPipe:
    """Factory for a connected (gcs_end, vehicle_end) pair of in-memory transports."""

    uplink: ImpairedQueue
    downlink: ImpairedQueue
    gcs_end: PipeEnd = field(init=False)
    vehicle_end: PipeEnd = field(init=False)

    def __post_init__(self) -> None:
        self.gcs_end = PipeEnd(self.uplink, self.downlink, "gcs")
        self.vehicle_end = PipeEnd(self.downlink, self.uplink, "vehicle")

    @classmethod
    def pair(cls, clock: Clock, uplink: LinkImpairment | None = None,
             downlink: LinkImpairment | None = None) -> tuple[PipeEnd, PipeEnd]:
        """Return ``(gcs_end, vehicle_end)``.

        ``uplink`` acts on gcs -> vehicle datagrams (default 40 ms), ``downlink`` on
        vehicle -> gcs (default 0). ``clock`` returns simulated seconds.
        """
        pipe = cls.create(clock, uplink, downlink)
        return pipe.gcs_end, pipe.vehicle_end

    @classmethod
    def create(cls, clock: Clock, uplink: LinkImpairment | None = None,
               downlink: LinkImpairment | None = None) -> "MemoryPipe":
        """Like :meth:`pair` but returns the pipe (access to both queues and ``next_due``)."""
        up = ImpairedQueue(clock, uplink if uplink is not None else DEFAULT_UPLINK)
        down = ImpairedQueue(clock, downlink if downlink is not None else DEFAULT_DOWNLINK)
        return cls(up, down)

    def next_due(self) -> float | None:
        """Earliest arrival time of anything in flight in either direction, or None."""
        times = [t for t in (self.uplink.next_due(), self.downlink.next_due()) if t is not None]
        return min(times) if times else None


class ImpairedTransport:
    """Impairment around a real transport (e.g. UDP) on a clock: incoming datagrams are delayed /
    dropped by ``incoming``, outgoing ones by ``outgoing``. Used by ``plant-sim serve`` for the
    real-time rig (the vehicle's incoming direction is the uplink).

    Delayed outgoing datagrams leave on a later :meth:`recv`/:meth:`send`/:meth:`pump` call at or
    after their due time (the runtime polls at every :meth:`next_due`).
    """

    arrivals_predictable = False

    def __init__(self, inner: Transport, clock: Clock, incoming: LinkImpairment, outgoing: LinkImpairment) -> None:
        self.inner = inner
        self.clock = clock
        self._in = ImpairedQueue(clock, incoming)
        self._out = ImpairedQueue(clock, outgoing)
        self._direct_in = incoming.is_ideal
        self._direct_out = outgoing.is_ideal

    def fileno(self) -> int:
        return self.inner.fileno()  # type: ignore[attr-defined]

    def send(self, data: bytes) -> None:
        if self._direct_out:
            self.inner.send(data)
            return
        self._out.push(data)
        self.pump()

    def pump(self) -> None:
        """Hand every due outgoing datagram to the inner transport."""
        for data in self._out.pop_due():
            self.inner.send(data)

    def recv(self) -> list[bytes]:
        if not self._direct_out:
            self.pump()
        fresh = self.inner.recv()
        if self._direct_in:
            return fresh
        for data in fresh:
            self._in.push(data)
        return self._in.pop_due()

    def next_due(self) -> float | None:
        times = [t for t in (self._in.next_due(), self._out.next_due()) if t is not None]
        return min(times) if times else None

    @property
    def stats(self) -> dict[str, int]:
        """Impairment counters: datagrams in/out through the queues and how many were dropped."""
        return {"in_sent": self._in.sent, "in_dropped": self._in.dropped,
                "out_sent": self._out.sent, "out_dropped": self._out.dropped}

    def close(self) -> None:
        self.inner.close()


def next_due(*ends: PipeEnd) -> float | None:
    """Earliest ``next_due()`` over several pipe ends (None when nothing is in flight)."""
    times = [t for t in (e.next_due() for e in ends) if t is not None]
    return min(times) if times else None


__all__ = ["Clock", "Transport", "LinkImpairment", "ImpairedQueue", "PipeEnd", "MemoryPipe", "ImpairedTransport",
           "DEFAULT_UPLINK", "DEFAULT_DOWNLINK", "next_due"]
