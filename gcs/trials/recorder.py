"""Collects a run's time series tick by tick into one preallocated table (cheap per tick).

Used by the fast runner (one row per station tick: the sim's truth next to what the station did)
and by the real-time runner (rows from the sim's truth log joined with the station's records).

Besides the columns scoring needs (:class:`~gcs.trials.metrics.TrialRecord`), a run can record what
the station sent and the true velocity (keyword arguments of :meth:`Recorder.add`); they end up in the
run's Parquet time series (``gcs.trials.report``) and stay NaN when a runner does not pass them.

The table is one float64 array, a row per sample; its columns are laid out so that the simulator's
per-tick truth is one contiguous slice (:data:`TRUTH` in the order of
:data:`plant_sim.state.RECORD_ROW_FIELDS`) and the station's values another (:data:`STATION`):
the fast runner writes each with one array operation (:meth:`Recorder.add_row`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.trials.metrics import TrialRecord

NAN = math.nan


def _layout(*widths: tuple[str, int]) -> dict[str, slice]:
    out, i = {}, 0
    for name, w in widths:
        out[name] = slice(i, i + w)
        i += w
    return out


#: column slices of the table; the truth block's order is plant_sim.state.RECORD_ROW_FIELDS (the
#: simulator writes it in one piece), then the station's values, then the optional torque estimate
COLUMNS = _layout(("t", 1),
                  ("position", 3), ("velocity", 3), ("q", 4), ("landed", 1), ("thrust", 4), ("f_true", 3),
                  ("tq_true", 3), ("wind", 3),
                  ("reference", 3), ("f_est", 3), ("u", 3), ("measured", 3), ("sp_q", 4), ("sp_thrust", 1),
                  ("tq_est", 3))
WIDTH = COLUMNS["tq_est"].stop
#: the simulator's truth (24 floats: position 3, velocity 3, q 4, landed 1 (0/1), rotor thrusts 4, force 3,
#: torque 3, wind 3) and the station's values (reference 3, F̂ 3, u_T 3, measured 3, setpoint q 4, thrust 1)
TRUTH = slice(COLUMNS["position"].start, COLUMNS["wind"].stop)
STATION = slice(COLUMNS["reference"].start, COLUMNS["sp_thrust"].stop)
_STATION_NAN = (NAN,) * (STATION.stop - STATION.start - 3)   # the station's values without a step yet


def _empty_rows(n: int) -> np.ndarray:
    """n rows as an unwritten sample reads: NaN, except q = (1, 0, 0, 0), rotor thrust 0, not landed."""
    rows = np.full((n, WIDTH), NAN)
    rows[:, COLUMNS["q"]] = (1.0, 0.0, 0.0, 0.0)
    rows[:, COLUMNS["thrust"]] = 0.0
    rows[:, COLUMNS["landed"]] = 0.0
    rows[:, COLUMNS["t"]] = 0.0
    return rows


@dataclass
class SeriesRecord(TrialRecord):
    """A :class:`TrialRecord` with the optional columns that are only exported, never scored."""

    setpoint_q_wxyz: np.ndarray | None = None    # attitude setpoint sent (SET_ATTITUDE_TARGET), (n, 4)
    setpoint_thrust: np.ndarray | None = None    # normalized collective thrust sent, 0..1, (n,)
    velocity_ned: np.ndarray | None = None       # true velocity, NED m/s, (n, 3)


class Recorder:
    """Append-only table of per-tick samples; :meth:`record` returns a :class:`TrialRecord`."""

    def __init__(self, capacity: int) -> None:
        self.n = 0
        self._rows = _empty_rows(max(int(capacity), 1))

    def _grow(self) -> None:
        self._rows = np.concatenate([self._rows, _empty_rows(self._rows.shape[0])])

    def add(self, t: float, position, reference, q, thrust, landed: bool, f_true, f_est, tq_true, tq_est,
            u, measured, wind, *, setpoint_q_wxyz=None, setpoint_thrust: float | None = None,
            velocity=None) -> None:
        """One sample; any vector may be None (stored as NaN).

        Optional (export only): ``setpoint_q_wxyz`` and ``setpoint_thrust`` as the station sent them
        this tick (``StepRecord.setpoint_q_wxyz`` / ``.setpoint_thrust``), ``velocity`` the true NED
        velocity (m/s).
        """
        if self.n >= self._rows.shape[0]:
            self._grow()
        row = self._rows[self.n]
        c = COLUMNS
        row[0] = t
        row[c["position"]] = position
        row[c["q"]] = q
        row[c["thrust"]] = thrust
        row[c["landed"]] = 1.0 if landed else 0.0
        for name, value in (("reference", reference), ("f_true", f_true), ("f_est", f_est), ("tq_true", tq_true),
                            ("tq_est", tq_est), ("u", u), ("measured", measured), ("wind", wind),
                            ("sp_q", setpoint_q_wxyz), ("velocity", velocity)):
            if value is not None:
                row[c[name]] = value
        if setpoint_thrust is not None:
            row[c["sp_thrust"]] = setpoint_thrust
        self.n += 1

    def add_row(self, t: float, write_truth, reference, step=None, tq_est=None) -> np.ndarray:
        """One sample the fast way: ``write_truth(view)`` fills the 24 truth columns (:data:`TRUTH`, e.g.
        :meth:`plant_sim.vehicle.SimVehicle.record_row`); ``reference`` (m, NED); ``step`` the station's
        latest :class:`gcs.station.StepRecord` (None: its columns stay NaN); ``tq_est`` the attitude
        observer's torque estimate (N·m, FRD) or None. Returns the truth view (read-only use)."""
        if self.n >= self._rows.shape[0]:
            self._grow()
        row = self._rows[self.n]
        row[0] = t
        truth = row[TRUTH]
        write_truth(truth)
        if step is not None:
            row[STATION] = (*reference, *_or_nan(step.disturbance_force_ned, 3), *_or_nan(step.u_T, 3),
                            *_or_nan(step.position_ned, 3), *_or_nan(step.setpoint_q_wxyz, 4),
                            NAN if step.setpoint_thrust is None else step.setpoint_thrust)
        else:
            row[STATION] = (*reference, *_STATION_NAN)
        if tq_est is not None:
            row[COLUMNS["tq_est"]] = tq_est
        self.n += 1
        return truth

    def _col(self, name: str) -> np.ndarray:
        """A copy of one column block over the samples so far: (n,) for a width-1 column, else (n, w)."""
        s = COLUMNS[name]
        block = self._rows[:self.n, s]
        return (block[:, 0] if s.stop - s.start == 1 else block).copy()

    def record(self) -> SeriesRecord:
        col = self._col
        return SeriesRecord(
            t=col("t"), position_ned=col("position"), reference_ned=col("reference"),
            q_wxyz=col("q"), rotor_thrust_N=col("thrust"), landed=col("landed") != 0.0,
            force_true_ned_N=col("f_true"), force_est_ned_N=col("f_est"),
            torque_true_frd_Nm=col("tq_true"), torque_est_frd_Nm=col("tq_est"),
            force_cmd_ned_N=col("u"), measured_ned=col("measured"), wind_ned=col("wind"),
            setpoint_q_wxyz=col("sp_q"), setpoint_thrust=col("sp_thrust"),
            velocity_ned=col("velocity"))


def _or_nan(values, n: int) -> tuple:
    """``values`` as a tuple, or n NaNs for None."""
    return (NAN,) * n if values is None else tuple(values)
