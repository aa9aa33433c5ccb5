"""What every disturbance estimator shares, and the input model the observers see.

An estimator turns measurements and the force that was applied into F̂_d (N, NED), the lumped
disturbance of seed 003 eq. 1/4 (drag, wind, thrust-model error); the controller then applies
u_d = −F̂_d (eq. 12/15/20). Estimators are stepped once per control step, *before* the feedback law,
with the force u_T applied during the previous step (causal: that is what moved the vehicle).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from gcs.control.base import ZERO3, Measurement, Reference, Vec3


@dataclass
class StepContext:
    """Everything an estimator may use in one step."""

    meas: Measurement
    ref: Reference
    dt: float                 # s since the previous step
    u_applied: Vec3           # u_T applied over the previous step, N, NED (after the output limits)
    u_observed: Vec3          # the same force as the vehicle is believed to feel it (delay/lag model)
    saturated: bool           # the previous output hit a limit
    feedback: Any             # the feedback law (MRAC needs its closed-loop model and state)


class InputModel:
    """What the observers assume about the actuation path between the commanded u_T and the force
    the vehicle feels, as it shows in the measurements: a pure delay (uplink + measurement latency,
    s) followed by a first-order lag, separately for the vertical force (ESC/motor lag) and the
    horizontal force, which needs the attitude loop to tilt the thrust first (more delay).
    All zero = the paper's observers (the commanded force is felt at once).
    """

    def __init__(self, delay_s: float = 0.0, lag_z_s: float = 0.0, lag_xy_s: float | None = None,
                 delay_xy_s: float | None = None) -> None:
        self.delay_z_s = max(0.0, delay_s)
        self.delay_xy_s = self.delay_z_s if delay_xy_s is None else max(0.0, delay_xy_s)
        self.delay_s = max(self.delay_z_s, self.delay_xy_s)
        self.lag_z_s = max(0.0, lag_z_s)
        self.lag_xy_s = self.lag_z_s if lag_xy_s is None else max(0.0, lag_xy_s)
        self.lag_s = max(self.lag_z_s, self.lag_xy_s)
        self._queue: deque[tuple[float, Vec3]] = deque()
        self._lagged: Vec3 | None = None
        self._initial: Vec3 | None = None

    @property
    def identity(self) -> bool:
        return self.delay_s == 0.0 and self.lag_s == 0.0

    def reset(self, u: Vec3) -> None:
        self._queue.clear()
        self._lagged = u
        self._initial = u

    def _delayed(self, t: float, delay: float) -> Vec3:
        """The force that was commanded at t − delay (the queue is oldest first)."""
        due = t - delay + 1e-9
        found = None
        for tq, uq in self._queue:
            if tq <= due:
                found = uq
            else:
                break
        if found is None:
            return self._initial if self._initial is not None else self._queue[0][1]
        return found

    def step(self, t: float, u: Vec3, dt: float) -> Vec3:
        """Push the force applied from time ``t`` on; return the force felt at ``t``."""
        if self.identity:
            return u
        q = self._queue
        q.append((t, u))
        due = t - self.delay_s + 1e-9
        while len(q) >= 2 and q[1][0] <= due:
            q.popleft()
        fz = self._delayed(t, self.delay_z_s)
        fxy = fz if self.delay_xy_s == self.delay_z_s else self._delayed(t, self.delay_xy_s)
        felt = (fxy[0], fxy[1], fz[2])
        if self.lag_s <= 0.0 or self._lagged is None:
            self._lagged = felt
            return felt
        axy = 1.0 - math.exp(-dt / self.lag_xy_s) if (dt > 0.0 and self.lag_xy_s > 0.0) else (1.0 if dt > 0.0 else 0.0)
        az = 1.0 - math.exp(-dt / self.lag_z_s) if (dt > 0.0 and self.lag_z_s > 0.0) else (1.0 if dt > 0.0 else 0.0)
        lg = self._lagged
        self._lagged = (lg[0] + axy * (felt[0] - lg[0]), lg[1] + axy * (felt[1] - lg[1]), lg[2] + az * (felt[2] - lg[2]))
        return self._lagged


class DisturbanceEstimator:
    """Base class. Subclasses implement ``_start`` and ``_step``; freezing and resuming are shared."""

    name = "none"

    def __init__(self, mass_kg: float) -> None:
        self.mass_kg = mass_kg
        self.frozen = False
        self.estimate: Vec3 = ZERO3
        self._needs_start = True
        self._seed: Vec3 = ZERO3

    def reset(self, fd0: Vec3 = ZERO3) -> None:
        """Restart; the first estimate will be ``fd0`` (N), for bumpless transfer."""
        self._seed = fd0
        self.estimate = fd0
        self._needs_start = True

    def restart(self, ctx: StepContext, fd0: Vec3) -> Vec3:
        """Start now from ``fd0`` (N) using this step's context; returns the estimate."""
        self._start(ctx, fd0)
        self._needs_start = False
        self._resume_pending = False
        return self.estimate

    def freeze(self, frozen: bool) -> None:
        if self.frozen and not frozen:
            self._resume_pending = True
        self.frozen = frozen

    def update(self, ctx: StepContext) -> Vec3:
        """One step: returns F̂_d (N, NED)."""
        if self._needs_start:
            self._start(ctx, self._seed)
            self._needs_start = False
            self._resume_pending = False
            return self.estimate
        if self.frozen:
            return self.estimate
        if getattr(self, "_resume_pending", False):
            self._resume(ctx)
            self._resume_pending = False
            return self.estimate
        self.estimate = self._step(ctx)
        return self.estimate

    # -- for subclasses ----------------------------------------------------------------------
    def _start(self, ctx: StepContext, fd0: Vec3) -> None:
        self.estimate = fd0

    def _resume(self, ctx: StepContext) -> None:
        """After a freeze: re-synchronise internal states to the measurement, keep F̂."""
        self._start(ctx, self.estimate)

    def _step(self, ctx: StepContext) -> Vec3:
        return self.estimate

    def key_gains(self) -> dict[str, float]:
        return {}


class NoEstimator(DisturbanceEstimator):
    """u_d = 0 (the plain PI of eq. 7: only the integrator attenuates disturbances)."""

    name = "none"

    def _start(self, ctx: StepContext, fd0: Vec3) -> None:
        self.estimate = ZERO3
