"""Reference paths the offboard session flies: take-off climbs and GCS descents.

Each path has ``sample(t) -> (position, velocity, acceleration)`` (NED m, m/s, m/s²; ``t`` in
station-clock seconds) and ``t_end`` (s), the shape :meth:`gcs.offboard.OffboardSession.follow`
takes for any path.
"""

from __future__ import annotations

import math

from gcs.offboard_types import Vec3


class MinimumJerkSegment:
    """Rest-to-rest minimum-jerk path p(t) = p0 + (p1 − p0)·(10τ³ − 15τ⁴ + 6τ⁵), τ = (t − t0)/T."""

    def __init__(self, p0: Vec3, p1: Vec3, t0: float, duration_s: float) -> None:
        self.p0 = p0
        self.p1 = p1
        self.t0 = t0
        self.duration_s = max(duration_s, 1e-3)

    @classmethod
    def with_peak_speed(cls, p0: Vec3, p1: Vec3, t0: float, peak_speed: float, min_s: float = 0.0
                        ) -> "MinimumJerkSegment":
        distance = math.dist(p0, p1)
        return cls(p0, p1, t0, max(min_s, 1.875 * distance / max(peak_speed, 1e-3)))  # peak v = 1.875 D / T

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration_s

    def sample(self, t: float) -> tuple[Vec3, Vec3, Vec3]:
        T = self.duration_s
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        s = tau ** 3 * (10 - 15 * tau + 6 * tau * tau)
        ds = 30 * tau * tau * (1 - tau) ** 2 / T
        dds = 60 * tau * (1 - 3 * tau + 2 * tau * tau) / (T * T)
        d = tuple(b - a for a, b in zip(self.p0, self.p1))
        return (tuple(a + s * di for a, di in zip(self.p0, d)),  # type: ignore[return-value]
                tuple(ds * di for di in d), tuple(dds * di for di in d))


class ConstantSpeedDescent:
    """Straight descent at ``speed`` m/s with a smooth (minimum-jerk) start; NED, clock seconds."""

    def __init__(self, p0: Vec3, p1: Vec3, t0: float, speed: float, ramp_s: float = 1.0) -> None:
        self.p0 = p0
        self.p1 = p1
        self.t0 = t0
        self.speed = speed
        self.ramp_s = ramp_s
        self.distance = math.dist(p0, p1)
        self.direction = tuple((b - a) / self.distance for a, b in zip(p0, p1)) if self.distance > 0 else (0, 0, 0)
        ramp_distance = 0.5 * speed * ramp_s  # distance covered while the speed ramps up (smoothstep area)
        self.t_end = t0 + ramp_s + max(self.distance - ramp_distance, 0.0) / max(speed, 1e-3)

    def sample(self, t: float) -> tuple[Vec3, Vec3, Vec3]:
        dt = max(t - self.t0, 0.0)
        if dt < self.ramp_s:  # speed follows a smoothstep 3τ² − 2τ³ from 0 to v
            tau = dt / self.ramp_s
            s = self.speed * self.ramp_s * (tau ** 3 - 0.5 * tau ** 4)
            v = self.speed * (3 * tau * tau - 2 * tau ** 3)
            a = self.speed * (6 * tau - 6 * tau * tau) / self.ramp_s
        else:
            s = 0.5 * self.speed * self.ramp_s + self.speed * (dt - self.ramp_s)
            v, a = self.speed, 0.0
        if s >= self.distance:
            s, v, a = self.distance, 0.0, 0.0
        d = self.direction
        return (tuple(p + s * di for p, di in zip(self.p0, d)), tuple(v * di for di in d),  # type: ignore[return-value]
                tuple(a * di for di in d))
