"""Example plug-in (docs/ADD_A_CONTROLLER.md): a disturbance observer as a discrete alpha filter.

Each step it takes the disturbance the last step implies from Newton's law (as seed 000 eq. 6),
    F_k = m (v_k − v_{k−1}) / h − u_T − m G,
and filters it: F̂_{k+1} = F̂_k + α (F_k − F̂_k), α = 1 − exp(−2π f h).
"""

from __future__ import annotations

import math

from gcs.control.base import GRAVITY
from gcs.control.estimators.base import DisturbanceEstimator
from gcs.control.plugins import register_estimator


@register_estimator("alpha_filter_do")          # [estimator] kind = "alpha_filter_do"
class AlphaFilterDo(DisturbanceEstimator):
    name = "alpha_filter_do"

    def __init__(self, mass_kg: float, observer_hz: float) -> None:
        super().__init__(mass_kg)
        self.observer_hz = observer_hz
        self._v_prev = None

    @classmethod
    def from_config(cls, est, ctx):                # est: the [estimator] table; ctx: mass, dt, ...
        return cls(ctx.mass_kg, ctx.observer_hz(est, default=1.0))

    def _start(self, ctx, fd0):                    # bumpless (re)start from fd0 (N)
        self._v_prev = ctx.meas.velocity_ned
        self.estimate = fd0

    def _step(self, ctx):                          # one control step: return F̂_d (N, NED)
        h, v, u, m = ctx.dt, ctx.meas.velocity_ned, ctx.u_observed, self.mass_kg
        if h <= 0.0:
            return self.estimate
        a = 1.0 - math.exp(-2.0 * math.pi * self.observer_hz * h)
        implied = [m * (v[i] - self._v_prev[i]) / h - u[i] - (m * GRAVITY if i == 2 else 0.0) for i in range(3)]
        self._v_prev = v
        return tuple(f + a * (x - f) for f, x in zip(self.estimate, implied))

    def key_gains(self):
        return {"observer_hz": self.observer_hz}
