"""A tiny position plant for testing and tuning controllers without the full simulator.

m p̈ = F + m G + F_d (seed 003 eq. 1), where the applied force F is the commanded u_T after a pure
delay (the rig's ≈ 40 ms link) and a first-order lag (ESC τ = 0.1 s), sampled by a 50 Hz controller.
Integrated exactly between substeps (constant acceleration per substep). NED, SI units.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

from gcs.control.base import GRAVITY, Measurement, Vec3


class DelayedLagPlant:
    """Point mass with delayed, lagged force input; ``disturbance(t) -> F_d (N, NED)``."""

    def __init__(self, mass_kg: float, *, delay_s: float = 0.04, lag_s: float = 0.1, dt: float = 0.02,
                 substeps: int = 10, disturbance: Callable[[float], Vec3] | None = None,
                 position_ned: Vec3 = (0.0, 0.0, -1.0)) -> None:
        self.m = mass_kg
        self.dt = dt
        self.substeps = substeps
        self.delay_steps = int(round(delay_s / dt))
        self.lag_s = lag_s
        self.disturbance = disturbance or (lambda t: (0.0, 0.0, 0.0))
        self.t = 0.0
        self.p = list(position_ned)
        self.v = [0.0, 0.0, 0.0]
        hover = (0.0, 0.0, -mass_kg * GRAVITY)
        self.force = list(hover)  # the force acting now (after delay and lag)
        self._queue: deque[Vec3] = deque([hover] * self.delay_steps)

    def measure(self) -> Measurement:
        return Measurement(self.t, (self.p[0], self.p[1], self.p[2]), (self.v[0], self.v[1], self.v[2]))

    def step(self, u_T: Vec3) -> Measurement:
        """Apply the command for one control period; returns the next measurement."""
        self._queue.append(u_T)
        cmd = self._queue.popleft()
        h = self.dt / self.substeps
        a_lag = 1.0 - math.exp(-h / self.lag_s) if self.lag_s > 0 else 1.0
        for _ in range(self.substeps):
            fd = self.disturbance(self.t)
            for i in range(3):
                self.force[i] += a_lag * (cmd[i] - self.force[i])
                acc = (self.force[i] + fd[i]) / self.m + (GRAVITY if i == 2 else 0.0)
                self.p[i] += self.v[i] * h + 0.5 * acc * h * h
                self.v[i] += acc * h
            self.t += h
        return self.measure()
