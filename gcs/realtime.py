"""Run a GroundStation at its rate (50 Hz) against ``time.monotonic`` in a background thread.

Scheduling uses absolute deadlines (t_k = t_0 + k·dt, never "sleep dt after the work"), so the
loop does not drift; a tick that starts late is measured, and if the loop falls more than one
period behind it skips ahead instead of bursting. Jitter = how late each tick starts against its
deadline, in ms; :meth:`RealtimeRunner.jitter_ms` gives p50/p99 over the recent ticks and the
station's snapshot shows the p99.

``install_signal_handlers(runner)`` turns SIGINT/SIGTERM into a stop request; whoever waits
(``gcs fly``) then calls ``station.shutdown()`` (Hold, or land when low) before exiting.
"""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np


class RealtimeRunner:
    """Ticks ``station`` every ``1/rate_hz`` s on ``clock`` in a daemon thread; stoppable.

    Also a station handle for the dashboard: snapshot/commands are forwarded to the station, and
    :meth:`shutdown` stops the thread and then shuts the station down (so the vehicle is left in
    Hold or landing, never streaming-then-silent).
    """

    def __init__(self, station, rate_hz: float | None = None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, jitter_window: int = 3000) -> None:
        self.station = station
        self.rate_hz = float(rate_hz or getattr(station, "rate_hz", 50.0))
        self.period_s = 1.0 / self.rate_hz
        self.clock = clock
        self.sleep = sleep
        self.lateness_s: deque[float] = deque(maxlen=jitter_window)
        self.ticks = 0
        self.skipped = 0
        self.errors = 0
        self.last_error: BaseException | None = None
        self._stop = threading.Event()
        self.stop_requested = threading.Event()   # set by signals or callers; the owner reacts
        self.stop_signal: int | None = None       # the signal that asked to stop, if any
        self._thread: threading.Thread | None = None
        station.runner = self

    # ---- lifecycle ---------------------------------------------------------------------------
    def start(self) -> "RealtimeRunner":
        if self._thread is not None:
            return self
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="gcs-50Hz", daemon=True)
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop ticking (returns once the thread has finished its current tick)."""
        self._stop.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout_s)
        self._thread = None

    def _loop(self) -> None:
        period = self.period_s
        next_deadline = self.clock()
        last_publish = next_deadline
        while not self._stop.is_set():
            now = self.clock()
            delay = next_deadline - now
            if delay > 0:
                self.sleep(delay)
                now = self.clock()
            self.lateness_s.append(max(0.0, now - next_deadline))
            try:
                self.station.tick()
            except Exception as exc:  # keep flying; the error is visible in the runner and events
                self.errors += 1
                self.last_error = exc
                if getattr(self.station, "closed", False):
                    break
                note = getattr(self.station, "_gcs_event", None)
                if note is not None and self.errors <= 5:
                    note(3, f"tick error: {type(exc).__name__}: {exc}")
            self.ticks += 1
            next_deadline += period
            behind = self.clock() - next_deadline
            if behind > period:  # more than a period late: skip the missed ticks, do not burst
                missed = int(behind // period)
                self.skipped += missed
                next_deadline += missed * period
            if now - last_publish >= 1.0:
                last_publish = now
                self.station.loop_jitter_p99_ms = self.jitter_ms()[1]

    def jitter_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of tick start lateness in ms over the recent window (None before any tick)."""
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
