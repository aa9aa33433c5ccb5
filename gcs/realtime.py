"""Run a GroundStation in real time on ``time.monotonic`` in a background thread, measurement-synchronous.

The loop of a mocap-driven ground station: the thread blocks on the transport (``select`` on its
socket, :meth:`gcs.link.transport.MavutilTransport.wait_readable`) and runs the control step as
soon as a datagram carrying a new position sample (LOCAL_POSITION_NED) has arrived, so every step
acts on a pose that is as young as the link allows, whatever the phase of the vehicle's telemetry
grid against this process. When no new pose arrives within the watchdog timeout (``watchdog_s``,
1.5 periods = 30 ms at 50 Hz) a watchdog step runs, and then one every period on absolute
deadlines while the telemetry stays away: the session (heartbeats, commands, arming, failsafes,
the setpoint stream) never depends on telemetry. Other datagrams (heartbeats, ACKs, status)
are drained when they arrive and do not trigger a step.

Measured per step: ``lateness`` (how late the step started against its trigger: the wake-up on a
pose, or the watchdog deadline; :meth:`RealtimeRunner.jitter_ms`), ``latency`` (wake-up on the
pose → setpoint sent, :meth:`RealtimeRunner.latency_ms`) and the position age (the station's
:meth:`~gcs.station.GroundStation.pose_age_ms`). The station's snapshot shows the p99 values.

``install_signal_handlers(runner)`` turns SIGINT/SIGTERM into a stop request; whoever waits
(``gcs fly``) then calls ``station.shutdown()`` (Hold, or land when low) before exiting.
"""

from __future__ import annotations

import select
import signal
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np


WATCHDOG_PERIODS = 1.5   # no new pose for this many periods → a watchdog step


class RealtimeRunner:
    """Steps ``station`` on each new position sample (watchdog: ``watchdog_s``) in a daemon thread.

    Also a station handle for the dashboard: snapshot/commands are forwarded to the station, and
    :meth:`shutdown` stops the thread and then shuts the station down (so the vehicle is left in
    Hold or landing, never streaming-then-silent).
    """

    def __init__(self, station, rate_hz: float | None = None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, jitter_window: int = 3000,
                 watchdog_s: float | None = None) -> None:
        self.station = station
        self.rate_hz = float(rate_hz or station.rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.watchdog_s = float(watchdog_s) if watchdog_s is not None else WATCHDOG_PERIODS * self.period_s
        self.clock = clock
        self.sleep = sleep
        self.lateness_s: deque[float] = deque(maxlen=jitter_window)
        self.latency_s: deque[float] = deque(maxlen=jitter_window)
        self.ticks = 0
        self.pose_ticks = 0
        self.watchdog_ticks = 0
        self.skipped = 0
        self.errors = 0
        self.last_error: BaseException | None = None
        self._stop = threading.Event()
        self.stop_requested = threading.Event()   # set by signals or callers; the owner reacts
        self.stop_signal: int | None = None       # the signal that asked to stop, if any
        self._thread: threading.Thread | None = None
        # how the transport blocks until readable, looked up once when the loop starts (transports
        # differ: wait_readable, an OS handle, or neither for in-memory pipes), not on every wait
        self._transport_wait: Callable[[float], object] | None = None
        self._transport_fileno: Callable[[], int] | None = None
        station.runner = self

    # ---- lifecycle ---------------------------------------------------------------------------
    def start(self) -> "RealtimeRunner":
        if self._thread is not None:
            return self
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="gcs-pose-sync", daemon=True)
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop stepping (returns once the thread has finished its current step)."""
        self._stop.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout_s)
        self._thread = None

    def _wait_input(self, timeout_s: float) -> None:
        """Block until the station's transport (or its mocap) is readable or ``timeout_s`` passed."""
        mocap_fd = self.station.mocap_fileno()
        fileno = self._transport_fileno
        if mocap_fd is not None:   # a mocap pose is a trigger too: wait on both handles
            fds = [mocap_fd]
            fd = fileno() if fileno is not None else -1
            if fd is not None and fd >= 0:
                fds.append(fd)
            try:
                select.select(fds, [], [], timeout_s)
            except (OSError, ValueError):
                self.sleep(min(timeout_s, 0.001))
            return
        wait = self._transport_wait
        if wait is not None:
            wait(timeout_s)
            return
        if fileno is not None:
            try:
                fd = fileno()
                if fd >= 0:
                    select.select([fd], [], [], timeout_s)
                    return
            except (OSError, ValueError, TypeError):
                pass
        self.sleep(min(timeout_s, 0.001))  # no OS handle (in-memory pipes): poll every 1 ms

    def _loop(self) -> None:
        period = self.period_s
        clock = self.clock
        station = self.station
        transport = station.link.transport
        wait = getattr(transport, "wait_readable", None)   # once per loop start (see __init__)
        fileno = getattr(transport, "fileno", None)
        self._transport_wait = wait if callable(wait) else None
        self._transport_fileno = fileno if callable(fileno) else None
        poll_input = station.poll_input
        next_watchdog = clock()   # the first step runs at once
        last_publish = next_watchdog
        while not self._stop.is_set():
            now = clock()
            wait = next_watchdog - now
            if wait > 0.0:
                self._wait_input(min(wait, 0.05))
                if self._stop.is_set():
                    break
            t_wake = clock()
            try:
                fresh = bool(poll_input())
            except Exception as exc:
                fresh = False
                self._note_error(exc)
                if station.closed:
                    break
            if fresh:
                trigger_t = t_wake
            elif t_wake >= next_watchdog:
                trigger_t = next_watchdog
            else:
                continue            # something else arrived (ACK, heartbeat): drained, keep waiting
            t_start = clock()
            self.lateness_s.append(max(0.0, t_start - trigger_t))
            try:
                station.tick()
            except Exception as exc:  # keep flying; the error is visible in the runner and events
                self._note_error(exc)
                if station.closed:
                    break
            t_done = clock()
            self.ticks += 1
            if fresh:
                self.pose_ticks += 1
                sent = station.sent_at
                self.latency_s.append((sent if sent is not None and sent >= t_wake else t_done) - t_wake)
                next_watchdog = t_start + self.watchdog_s
            else:
                self.watchdog_ticks += 1
                next_watchdog += period
                behind = t_done - next_watchdog
                if behind > period:  # more than a period late: skip the missed steps, do not burst
                    missed = int(behind // period)
                    self.skipped += missed
                    next_watchdog += missed * period
            if t_done - last_publish >= 1.0:
                last_publish = t_done
                station.loop_jitter_p99_ms = self.jitter_ms()[1]

    def _note_error(self, exc: BaseException) -> None:
        self.errors += 1
        self.last_error = exc
        if self.errors <= 5:
            self.station.note_event(3, f"tick error: {type(exc).__name__}: {exc}")

    def latency_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of wake-up on a new pose → setpoint sent, ms (None before any pose step)."""
        q = self.latency_quantiles_ms((50, 99))
        return (q.get("p50"), q.get("p99"))

    def latency_quantiles_ms(self, percents=(0, 10, 50, 90, 99, 99.9, 100)) -> dict[str, float]:
        """{"p50": ms, ...} of wake-up on a new pose → setpoint sent ({} before any pose step)."""
        if not self.latency_s:
            return {}
        a = np.fromiter(self.latency_s, float) * 1000.0
        return {f"p{p:g}": float(np.percentile(a, p)) for p in percents}

    def jitter_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of step start lateness against its trigger (pose wake-up or watchdog deadline),
        ms, over the recent window (None before any step)."""
        if not self.lateness_s:
            return None, None
        a = np.fromiter(self.lateness_s, float) * 1000.0
        return float(np.percentile(a, 50)), float(np.percentile(a, 99))

    # ---- the dashboard's station handle --------------------------------------------------------
    def snapshot(self):
        return self.station.snapshot()

    def shutdown(self):
        self.stop()
        return self.station.shutdown()

    def __getattr__(self, name: str):
        # arm, takeoff, hold, land, disarm, kill, set_controller, toggle_fans ... go to the station
        return getattr(self.station, name)


def install_signal_handlers(runner: RealtimeRunner) -> Callable[[], None]:
    """SIGINT/SIGTERM → ``runner.stop_requested``; returns a function restoring the old handlers.

    Must be called from the main thread.
    """
    def handler(signum, frame):  # noqa: ARG001
        runner.stop_signal = signum
        runner.stop_requested.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, h in old.items():
            signal.signal(sig, h)

    return restore
