"""Collects a run's time series tick by tick into preallocated arrays (cheap per tick).

Used by the fast runner (one row per station tick: the sim's truth next to what the station did)
and by the real-time runner (rows from the sim's truth log joined with the station's records).

Besides the columns scoring needs (:class:`~gcs.trials.metrics.TrialRecord`), a run can record what
the station sent and the true velocity (keyword arguments of :meth:`Recorder.add`); they end up in the
run's Parquet time series (``gcs.trials.report``) and stay NaN when a runner does not pass them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.trials.metrics import TrialRecord

NAN = math.nan


@dataclass
class SeriesRecord(TrialRecord):
    """A :class:`TrialRecord` with the optional columns that are only exported, never scored."""

    setpoint_q_wxyz: np.ndarray | None = None    # attitude setpoint sent (SET_ATTITUDE_TARGET), (n, 4)
    setpoint_thrust: np.ndarray | None = None    # normalized collective thrust sent, 0..1, (n,)
    velocity_ned: np.ndarray | None = None       # true velocity, NED m/s, (n, 3)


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
        self.sp_q = np.full((n, 4), NAN)
        self.sp_thrust = np.full(n, NAN)
        self.velocity = np.full((n, 3), NAN)

    def _grow(self) -> None:
        for name in ("t", "position", "reference", "q", "thrust", "landed", "f_true", "f_est", "tq_true",
                     "tq_est", "u", "measured", "wind", "sp_q", "sp_thrust", "velocity"):
            arr = getattr(self, name)
            pad = np.full_like(arr, NAN) if arr.dtype.kind == "f" else np.zeros_like(arr)
            setattr(self, name, np.concatenate([arr, pad]))

    def add(self, t: float, position, reference, q, thrust, landed: bool, f_true, f_est, tq_true, tq_est,
            u, measured, wind, *, setpoint_q_wxyz=None, setpoint_thrust: float | None = None,
            velocity=None) -> None:
        """One sample; any vector may be None (stored as NaN).

        Optional (export only): ``setpoint_q_wxyz`` and ``setpoint_thrust`` as the station sent them
        this tick (``StepRecord.setpoint_q_wxyz`` / ``.setpoint_thrust``), ``velocity`` the true NED
        velocity (m/s).
        """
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
        if setpoint_q_wxyz is not None:
            self.sp_q[i] = setpoint_q_wxyz
        if setpoint_thrust is not None:
            self.sp_thrust[i] = setpoint_thrust
        if velocity is not None:
            self.velocity[i] = velocity
        self.n += 1

    def record(self) -> SeriesRecord:
        n = self.n
        return SeriesRecord(
            t=self.t[:n].copy(), position_ned=self.position[:n].copy(), reference_ned=self.reference[:n].copy(),
            q_wxyz=self.q[:n].copy(), rotor_thrust_N=self.thrust[:n].copy(), landed=self.landed[:n].copy(),
            force_true_ned_N=self.f_true[:n].copy(), force_est_ned_N=self.f_est[:n].copy(),
            torque_true_frd_Nm=self.tq_true[:n].copy(), torque_est_frd_Nm=self.tq_est[:n].copy(),
            force_cmd_ned_N=self.u[:n].copy(), measured_ned=self.measured[:n].copy(), wind_ned=self.wind[:n].copy(),
            setpoint_q_wxyz=self.sp_q[:n].copy(), setpoint_thrust=self.sp_thrust[:n].copy(),
            velocity_ned=self.velocity[:n].copy())
