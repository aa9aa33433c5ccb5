"""Seed 002's finite-time generalized NDOB (eq. 24 / 25) on three independent axes of a momentum (force or torque).

The per-axis core the seed-002 TSMC laws use on the station and onboard (its momentum M may be a mass
or an inertia); the registered station estimator `gndob` (gndob.py) is the same law for the force.

Per axis, on a momentum p = M·v (M = m for the force observer, J_ii for the torque observer):

    ż   = u + b + f̂                      (u the applied force/torque, b the known rest of the dynamics)
    f̂   = λ1 sig^ϱ(p − z) + λ2 ∫ sig^(2ϱ−1)(p − z) dτ        (eq. 24; sig^a(x) = |x|^a sign x, eq. 2)

With ϱ = 1 this is seed 002's "traditional" generalized NDOB (eq. 22); ϱ < 1 gives the finite-time
version (Theorem 1). The estimate f̂ is in the momentum equation's units (N or N·m). Plain floats: it
runs at 50 Hz on the station and at the autopilot's rate onboard.
"""

from __future__ import annotations

import math


def sig(x: float, a: float) -> float:
    """|x|^a sign(x) (seed 002, eq. 2)."""
    if x == 0.0:
        return 0.0
    return math.copysign(abs(x) ** a, x)


class GeneralizedNdob:
    """Three independent axes of eq. 24 (or eq. 25), integrated with forward Euler at the call rate."""

    name = "gndob"

    def __init__(self, inertia: tuple[float, float, float], lambda1: float, lambda2: float, rho: float) -> None:
        if not (0.5 < rho <= 1.0):
            raise ValueError(f"rho must be in (0.5, 1] (got {rho!r})")
        self.M = tuple(float(v) for v in inertia)
        self.lambda1 = float(lambda1)
        self.lambda2 = float(lambda2)
        self.rho = float(rho)
        self.z = [0.0, 0.0, 0.0]
        self.integral = [0.0, 0.0, 0.0]
        self.estimate = (0.0, 0.0, 0.0)
        self._started = False
        self.frozen = False

    def reset(self, estimate=(0.0, 0.0, 0.0)) -> None:
        self.integral = [float(e) for e in estimate]
        self.estimate = tuple(float(e) for e in estimate)
        self._started = False

    def freeze(self, frozen: bool) -> None:
        self.frozen = bool(frozen)

    def update(self, v, u, b, dt: float):
        """One step: ``v`` the measured velocity (or body rate), ``u`` the applied force (torque) over the
        last interval, ``b`` the known remainder (m g e3, or −ω×Jω), ``dt`` s. Returns f̂ (3 floats)."""
        M = self.M
        if not self._started:
            # start with p − z = 0: the estimate is the integral state alone
            self.z = [M[i] * v[i] for i in range(3)]
            self._started = True
            return self.estimate
        if self.frozen or not dt > 0.0:
            return self.estimate
        l1, l2, r = self.lambda1, self.lambda2, self.rho
        r2 = 2.0 * r - 1.0
        f = self.estimate
        z, integ = self.z, self.integral
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            z[i] += dt * (u[i] + b[i] + f[i])          # ż = u + b + f̂ (eq. 24, first line)
            e = M[i] * v[i] - z[i]
            integ[i] += dt * l2 * sig(e, r2)         # λ2 ∫ sig^(2ϱ−1)(p − z)
            out[i] = l1 * sig(e, r) + integ[i]       # eq. 24, second line
        self.estimate = (out[0], out[1], out[2])
        return self.estimate

    def key_gains(self) -> dict[str, float]:
        return {"lambda1": self.lambda1, "lambda2": self.lambda2, "rho": self.rho}
