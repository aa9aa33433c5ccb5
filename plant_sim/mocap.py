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


def quat_perturb(q, rotvec) -> np.ndarray:
    """q ⊗ exp(rotvec/2): rotate q by a small body-frame rotation vector (rad); returns unit q, w ≥ 0."""
    rx, ry, rz = float(rotvec[0]), float(rotvec[1]), float(rotvec[2])
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    if angle < 1e-12:
        return np.array([w, x, y, z])
    s = math.sin(0.5 * angle) / angle
    dw, dx, dy, dz = math.cos(0.5 * angle), rx * s, ry * s, rz * s
    ow = w * dw - x * dx - y * dy - z * dz
    ox = w * dx + x * dw + y * dz - z * dy
    oy = w * dy - x * dz + y * dw + z * dx
    oz = w * dz + x * dy - y * dx + z * dw
    n = math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
    if ow < 0:
        n = -n
    return np.array([ow / n, ox / n, oy / n, oz / n])


class Mocap:
    """Schedules captures, adds noise, and releases samples after the latency."""

    def __init__(self, params: MocapParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.period = 1.0 / params.rate_hz
        self._next_k = 0
        self._pending: deque[tuple[float, MocapSample]] = deque()   # (available_at, sample)
        self.latest: MocapSample | None = None
        self._noise: list[list[float]] = []
        self._noise_i = 0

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

    def capture(self, t: float, position_ned, q_wxyz) -> None:
        """Record a capture at time t from the true pose (position m NED, q wxyz; any 3/4-sequences of
        floats; noise added here, the sample gets new arrays)."""
        p = self.params
        if self._noise_i >= len(self._noise):  # draw noise in batches (same stream, fewer calls)
            self._noise = self.rng.standard_normal((256, 6)).tolist()  # plain floats: 3-vector math below
            self._noise_i = 0
        n = self._noise[self._noise_i]
        self._noise_i += 1
        sp = p.position_noise_m
        pos = np.array((position_ned[0] + sp * n[0], position_ned[1] + sp * n[1], position_ned[2] + sp * n[2]))
        sa = p.attitude_noise_rad
        q = quat_perturb(q_wxyz, (sa * n[3], sa * n[4], sa * n[5])) if sa > 0 else np.array(q_wxyz, dtype=float)
        self._pending.append((t + p.latency_s, MocapSample(t, pos, q)))

    def release(self, now: float) -> list[MocapSample]:
        """Samples whose latency has elapsed by ``now`` (oldest first)."""
        out = []
        while self._pending and self._pending[0][0] <= now + 1e-9:
            out.append(self._pending.popleft()[1])
        if out:
            self.latest = out[-1]
        return out
