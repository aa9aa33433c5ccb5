"""Physical plausibility of the vehicle's telemetry: reject what no quadrotor can produce.

The station's only view of the vehicle is LOCAL_POSITION_NED. A broken (or forged) stream with
finite but absurd values — a position of 1e6 m, a vz of 3e38, a jump of 3 m in 20 ms, a clock
going backwards — would otherwise be flown on as if true. :class:`TelemetryPlausibility` checks
each sample against the previous accepted one before it enters the vehicle state:

- |p| ≤ ``max_position_m`` (an arena, not the planet),
- |v| ≤ ``max_speed_mps``,
- position jump ≤ ``max_speed_mps`` · Δt + ``position_margin_m`` (Δt = sample-time step, but never
  more than the receive-time step + 0.5 s, so a forged clock jump buys no room),
- velocity change ≤ ``max_accel_mps2`` · Δt + ``velocity_margin_mps``,
- ``time_boot_ms`` never going backwards.

A rejected sample is counted by cause and never reaches the controller; the station raises a
telemetry fault (loud event, Hold; see ``GroundStation._on_telemetry_fault``). The reference for
the next sample stays the last accepted one, so one glitch does not poison what follows; after a
backwards clock the checker restarts from the new sample (a rebooted vehicle), still faulted.
Units SI, NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class PlausibilityLimits:
    """What a multicopter can do (stated, generous for the rigs here; SI)."""

    max_speed_mps: float = 20.0
    max_accel_mps2: float = 50.0          # ~5 g
    max_position_m: float = 1000.0
    position_margin_m: float = 0.3        # mocap/EKF noise and a lost sample
    velocity_margin_mps: float = 2.0      # velocity noise; a touchdown stops ~1 m/s at once


@dataclass
class PlausibilityCounters:
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


class TelemetryPlausibility:
    """Checks LOCAL_POSITION_NED samples; :meth:`check` returns None (plausible) or the reason."""

    def __init__(self, limits: PlausibilityLimits | None = None) -> None:
        self.limits = limits or PlausibilityLimits()
        self.counters = PlausibilityCounters()
        self._last: tuple[float, int, tuple, tuple] | None = None   # (receive t, boot ms, p, v)
        self.last_reason: str | None = None

    def reset(self) -> None:
        self._last = None

    def _reject(self, cause: str, reason: str) -> str:
        self.counters.rejected[cause] = self.counters.rejected.get(cause, 0) + 1
        self.last_reason = reason
        return reason

    def check(self, now: float, time_boot_ms: int, p, v) -> str | None:
        lim = self.limits
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        dist = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        if not (dist <= lim.max_position_m):
            return self._reject("position", f"position {dist:.3g} m from the origin > {lim.max_position_m:g} m")
        if not (speed <= lim.max_speed_mps):
            return self._reject("speed", f"speed {speed:.3g} m/s > {lim.max_speed_mps:g} m/s")
        last = self._last
        if last is not None:
            t0, ms0, p0, v0 = last
            if time_boot_ms < ms0:
                self._last = (now, time_boot_ms, tuple(p), tuple(v))   # a restarted vehicle: re-anchor
                return self._reject("time_backwards",
                                    f"time_boot_ms went backwards ({ms0} → {time_boot_ms} ms)")
            dt = min(1e-3 * (time_boot_ms - ms0), max(now - t0, 0.0) + 0.5)
            jump = math.dist(p, p0)
            allowed = lim.max_speed_mps * dt + lim.position_margin_m
            if jump > allowed:
                return self._reject("jump", f"position jumped {jump:.3g} m in {dt * 1000:.0f} ms "
                                            f"(> {allowed:.2f} m at {lim.max_speed_mps:g} m/s)")
            dv = math.dist(v, v0)
            allowed_v = lim.max_accel_mps2 * dt + lim.velocity_margin_mps
            if dv > allowed_v:
                return self._reject("accel", f"velocity changed {dv:.3g} m/s in {dt * 1000:.0f} ms "
                                             f"(> {allowed_v:.2f} m/s at {lim.max_accel_mps2:g} m/s²)")
        self._last = (now, time_boot_ms, tuple(p), tuple(v))
        self.counters.accepted += 1
        return None


__all__ = ["PlausibilityLimits", "PlausibilityCounters", "TelemetryPlausibility"]
