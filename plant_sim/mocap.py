"""Motion-capture sensor model: fixed-rate pose samples with Gaussian noise and latency.

Captures happen at t = k / rate_hz (k integer) from the true pose at that physics step. Position
noise is white Gaussian (σ per axis, m); attitude noise is a small body-frame rotation with a
Gaussian rotation vector (σ per axis, rad): q_meas = q ⊗ exp(½ δθ). A sample becomes available
``latency_s`` after its capture.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from plant_sim.params import MocapParams
from plant_sim.state import MocapSample


def quat_perturb(q: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """q ⊗ exp(rotvec/2): rotate q by a small body-frame rotation vector (rad); returns unit q."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return q.copy()
    axis = rotvec / angle
    s = math.sin(0.5 * angle)
    dw, dx, dy, dz = math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s
    w, x, y, z = q
    out = np.array([w * dw - x * dx - y * dy - z * dz,
                    w * dx + x * dw + y * dz - z * dy,
                    w * dy - x * dz + y * dw + z * dx,
                    w * dz + x * dy - y * dx + z * dw])
    out /= np.linalg.norm(out)
    return out if out[0] >= 0 else -out


class Mocap:
    """Schedules captures, adds noise, and releases samples after the latency."""

    def __init__(self, params: MocapParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.period = 1.0 / params.rate_hz
        self._next_k = 0
        self._pending: deque[tuple[float, MocapSample]] = deque()   # (available_at, sample)
        self.latest: MocapSample | None = None

    def reset(self, t: float) -> None:
        self._next_k = int(math.floor(t / self.period + 1e-9))
        self._pending.clear()
        self.latest = None

    def capture_times(self, t_end: float) -> list[float]:
        """Capture instants ≤ t_end not yet taken (advances the schedule)."""
        out = []
        while self._next_k * self.period <= t_end + 1e-9:
            out.append(self._next_k * self.period)
            self._next_k += 1
        return out

    def capture(self, t: float, position_ned: np.ndarray, q_wxyz: np.ndarray) -> None:
        """Record a capture at time t from the true pose (noise added here)."""
        p = self.params
        pos = position_ned + self.rng.normal(0.0, p.position_noise_m, 3) if p.position_noise_m > 0 else position_ned.copy()
        q = quat_perturb(q_wxyz, self.rng.normal(0.0, p.attitude_noise_rad, 3)) if p.attitude_noise_rad > 0 \
            else q_wxyz.copy()
        self._pending.append((t + p.latency_s, MocapSample(t, pos, q)))

    def release(self, now: float) -> list[MocapSample]:
        """Samples whose latency has elapsed by ``now`` (oldest first)."""
        out = []
        while self._pending and self._pending[0][0] <= now + 1e-9:
            out.append(self._pending.popleft()[1])
        if out:
            self.latest = out[-1]
        return out
