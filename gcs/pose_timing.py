"""Measurement-synchronous input: which position sample a control step uses, and when it was taken.

- :class:`VehicleClockSync` maps a sample's vehicle time (``time_boot_ms``) onto the station clock.
- :class:`PoseSync` (a part of :class:`gcs.station.GroundStation`) decides whether a new position
  sample arrived (the trigger of a control step), marks it used and records its age (step time −
  sample time) and wait (step time − receive time), in s on the station clock.
"""

from __future__ import annotations

import math
from collections import deque

from gcs.station_record import percentiles_ms


class VehicleClockSync:
    """The vehicle → station clock offset (s), estimated from (receive stamp, sample time) pairs.

    Offset = the smallest receive − sample difference (the fastest delivery counts as zero transit),
    fixed after :attr:`OFFSET_SAMPLES` samples and moved only in steps of more than
    :attr:`OFFSET_STEP_S`, so consecutive sample times keep the vehicle's exact spacing (20 ms): the
    controllers' delay models count whole samples, never flicker with arrival jitter. A
    ``known_offset_s`` (fast mode: 0, one simulated clock) replaces the estimate.
    """

    #: samples used to fix the vehicle → station clock offset; re-fixed when it is off by more than
    #: OFFSET_STEP_S (clock drift of a real autopilot, ~20 ppm) — rarely, so sample times stay on
    #: the vehicle's exact grid
    OFFSET_SAMPLES = 50
    OFFSET_STEP_S = 0.0005
    OFFSET_WINDOW_S = 10.0

    def __init__(self) -> None:
        self.offset_s = math.inf          # min(receive − sample time): vehicle → station clock (s)
        self._n = 0                       # samples behind the offset estimate (since boot)
        # the offset's window (min, start); set by the first sample (OFFSET_SAMPLES ≥ 1), the
        # values here are never read (+inf: no window, nothing due)
        self._window_min = math.inf
        self._window_start = math.inf
        self.known_offset_s: float | None = None  # set when the offset is known exactly
        self._last_boot_ms: int | None = None

    def sample_time(self, stamp: float, boot_ms: int) -> float:
        """The sample time (its ``time_boot_ms``) on the station clock, s; ``stamp`` is its receive
        time on the station clock (s)."""
        if self._last_boot_ms is not None and boot_ms < self._last_boot_ms:   # the vehicle rebooted
            self.offset_s = math.inf
            self._n = 0
        self._last_boot_ms = boot_ms
        sample_t = 1e-3 * boot_ms
        if self.known_offset_s is not None:   # known (fast mode: one simulated clock)
            self.offset_s = self.known_offset_s
            return sample_t + self.offset_s
        d = stamp - sample_t
        off = self.offset_s
        n = self._n = self._n + 1
        if n <= self.OFFSET_SAMPLES or d < off - self.OFFSET_STEP_S:
            self.offset_s = min(off, d) if n <= self.OFFSET_SAMPLES else d
            self._window_min = d
            self._window_start = stamp
        else:
            wmin = min(self._window_min, d)
            self._window_min = wmin
            if stamp - self._window_start >= self.OFFSET_WINDOW_S:
                if wmin > off + self.OFFSET_STEP_S:   # the vehicle's clock runs slow against ours
                    self.offset_s = wmin
                self._window_min = math.inf
                self._window_start = stamp
        return sample_t + self.offset_s


class PoseSync:
    """The station's pose trigger (a mixin of :class:`gcs.station.GroundStation`; uses its ``link``,
    ``clock``, ``_lock``, ``closed`` and the mocap attachment's ``mocap``/``_mocap_pose``)."""

    def _init_pose_sync(self) -> None:
        # measurement-synchronous control: update the controller only on a new position sample
        self.pose_sync = True
        self._pose_used_stamp: float | None = None   # receive stamp of the pose the last step used
        self.clock_sync = VehicleClockSync()
        self.pose_ages_s: deque[float] = deque(maxlen=3000)    # per control step: step − sample time
        self.pose_waits_s: deque[float] = deque(maxlen=3000)   # per control step: step − receive time
        self.pose_steps = 0
        self.watchdog_steps = 0
        self._pose_age_s: float | None = None
        self._meas_t: float | None = None            # sample time of the latest pose, station clock

    @property
    def vehicle_clock_offset_s(self) -> float | None:
        """The exact vehicle → station clock offset (s) when known (fast mode: 0), else None."""
        return self.clock_sync.known_offset_s

    @vehicle_clock_offset_s.setter
    def vehicle_clock_offset_s(self, value: float | None) -> None:
        self.clock_sync.known_offset_s = value

    def _pose_stamp(self) -> float | None:
        """Receive time of the latest position sample (the trigger of a control step): the latest
        mocap pose when a mocap is attached, else LOCAL_POSITION_NED."""
        if self.mocap is not None:
            pose = self._mocap_pose
            return pose.received if pose is not None else None
        return self.link.state.received_at.get("position")

    def new_pose_available(self) -> bool:
        """True when a position sample arrived that no control step has used yet."""
        stamp = self._pose_stamp()
        return stamp is not None and stamp != self._pose_used_stamp

    def poll_input(self) -> bool:
        """Drain the transport now (non-blocking) and say whether a new position sample arrived.

        The runners call this when the transport became readable; a True answer means "run the
        control step now" (:meth:`tick`)."""
        with self._lock:
            if self.closed:
                return False
            self.link.now = self.clock()
            self.link.poll()
            if self.mocap is not None:
                self._poll_mocap()
            return self.new_pose_available()

    def _take_pose(self, now: float) -> bool:
        """Mark the latest position sample as used by this step; records its age. False: none new."""
        if not self.new_pose_available():
            return False
        st = self.link.state
        stamp = self._pose_stamp()
        self._pose_used_stamp = stamp
        boot_ms = st.position_time_boot_ms
        if self.mocap is not None:   # the mocap's capture time (ms) on the station clock
            boot_ms = int(round(self._mocap_pose.t * 1000.0)) if math.isfinite(self._mocap_pose.t) else None
        if boot_ms is not None:
            sample_t = self.clock_sync.sample_time(stamp, boot_ms)
            self._pose_age_s = now - sample_t
            self.pose_ages_s.append(self._pose_age_s)
            self._meas_t = sample_t
        else:
            self._pose_age_s = now - stamp
            self._meas_t = None
        self.pose_waits_s.append(now - stamp)
        return True

    def pose_age_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of the position age at the control steps, ms, over the recent steps.

        Age = step time − the sample's time (LOCAL_POSITION_NED ``time_boot_ms``), mapped onto the
        station clock by :attr:`vehicle_clock_offset_s` when it is known (fast mode: 0, one clock),
        else by the smallest receive − sample difference seen (real time: the fastest delivery
        counts as zero transit, about 0.1 ms on loopback UDP; ``time_boot_ms`` has 1 ms resolution,
        exact for the bundled sim whose telemetry leaves on a 1 ms grid)."""
        return percentiles_ms(self.pose_ages_s)

    def pose_wait_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of receive → control step, ms (exact: one clock)."""
        return percentiles_ms(self.pose_waits_s)
