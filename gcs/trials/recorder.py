"""Collects a run's time series tick by tick into preallocated arrays (cheap per tick).

Used by the fast runner (one row per station tick: the sim's truth next to what the station did)
and by the real-time runner (rows from the sim's truth log joined with the station's records).
"""

from __future__ import annotations

import math

import numpy as np

from gcs.trials.metrics import TrialRecord

NAN = math.nan


class Recorder:
    """Append-only table of per-tick samples; :meth:`record` returns a :class:`TrialRecord`."""

    def __init__(self, capacity: int) -> None:
        n = max(int(capacity), 1)
        self.n = 0
        self.t = np.zeros(n)
        self.position = np.full((n, 3), NAN)
        self.reference = np.full((n, 3), NAN)
        self.q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.thrust = np.zeros((n, 4))
        self.landed = np.zeros(n, dtype=bool)
        self.f_true = np.full((n, 3), NAN)
        self.f_est = np.full((n, 3), NAN)
        self.tq_true = np.full((n, 3), NAN)
        self.tq_est = np.full((n, 3), NAN)
        self.u = np.full((n, 3), NAN)
        self.measured = np.full((n, 3), NAN)
        self.wind = np.full((n, 3), NAN)

    def _grow(self) -> None:
        for name in ("t", "position", "reference", "q", "thrust", "landed", "f_true", "f_est", "tq_true",
                     "tq_est", "u", "measured", "wind"):
            arr = getattr(self, name)
            pad = np.full_like(arr, NAN) if arr.dtype.kind == "f" else np.zeros_like(arr)
            setattr(self, name, np.concatenate([arr, pad]))

    def add(self, t: float, position, reference, q, thrust, landed: bool, f_true, f_est, tq_true, tq_est,
            u, measured, wind) -> None:
        """One sample; any vector may be None (stored as NaN)."""
        if self.n >= self.t.shape[0]:
            self._grow()
        i = self.n
        self.t[i] = t
        self.position[i] = position
        if reference is not None:
            self.reference[i] = reference
        self.q[i] = q
        self.thrust[i] = thrust
        self.landed[i] = landed
        if f_true is not None:
            self.f_true[i] = f_true
        if f_est is not None:
            self.f_est[i] = f_est
        if tq_true is not None:
            self.tq_true[i] = tq_true
        if tq_est is not None:
            self.tq_est[i] = tq_est
        if u is not None:
            self.u[i] = u
        if measured is not None:
            self.measured[i] = measured
        if wind is not None:
            self.wind[i] = wind
        self.n += 1

    def record(self) -> TrialRecord:
        n = self.n
        return TrialRecord(
            t=self.t[:n].copy(), position_ned=self.position[:n].copy(), reference_ned=self.reference[:n].copy(),
            q_wxyz=self.q[:n].copy(), rotor_thrust_N=self.thrust[:n].copy(), landed=self.landed[:n].copy(),
            force_true_ned_N=self.f_true[:n].copy(), force_est_ned_N=self.f_est[:n].copy(),
            torque_true_frd_Nm=self.tq_true[:n].copy(), torque_est_frd_Nm=self.tq_est[:n].copy(),
            force_cmd_ned_N=self.u[:n].copy(), measured_ned=self.measured[:n].copy(), wind_ned=self.wind[:n].copy())
