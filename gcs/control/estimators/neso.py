"""Seed 004's extended state observer, translational channel (eqs. 15–23) in its linear form.

Per axis of the world frame: v̂' = a_applied + d̂ + 2w (v − v̂),  d̂' = w² (v − v̂), with a_applied the
commanded specific force plus gravity and d̂ the lumped disturbance as an acceleration (seed 004's d1,
d5: m/s²). With full-state measurement (Assumption 1) and the bandwidth parametrization W1 of eq. 21
the nonlinear ESO's gains reduce to these at small tilt: the coordinate maps S1 (J1 = I) leave the
velocity channel unscaled. CHOICE, stated: the position/attitude coupling rows are not used here.
"""

from __future__ import annotations


class VelocityEso:
    name = "neso"

    def __init__(self, bandwidth: float) -> None:
        if not bandwidth > 0.0:
            raise ValueError("bandwidth must be > 0")
        self.w = float(bandwidth)
        self.reset()

    def reset(self) -> None:
        self.v_hat = None
        self.d_hat = [0.0, 0.0, 0.0]
        self.frozen = False

    def freeze(self, frozen: bool) -> None:
        self.frozen = bool(frozen)

    def update(self, v, a_applied, dt: float):
        if self.v_hat is None:
            self.v_hat = [float(c) for c in v]
            return tuple(self.d_hat)
        if self.frozen or not dt > 0.0:
            return tuple(self.d_hat)
        w = self.w
        for i in range(3):
            err = v[i] - self.v_hat[i]
            self.v_hat[i] += dt * (a_applied[i] + self.d_hat[i] + 2.0 * w * err)
            self.d_hat[i] += dt * (w * w * err)
        return tuple(self.d_hat)

    def key_gains(self) -> dict[str, float]:
        return {"w": self.w}
