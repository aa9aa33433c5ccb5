"""Model-reference adaptive disturbance rejection (seed 003 eq. 18–22): MRAC, I-MRAC, PI + Adaptive.

Per axis (decoupled, identical models), with X = [p, v] (MRAC) or [p, v, s] (I-MRAC):

    Ẋ_m = A_m X_m + B_m r (+ B u_ff)                  reference model, eq. 18
    e   = X − X_m
    F̂_d = Θ̂ᵀ Φ(X, u_T),   u_d = −Θ̂ᵀ Φ                eq. 19–20
    dΘ̂/dt = Γ Proj(Θ̂, Φ (eᵀ P B − ν Φᵀ Θ̂ · c))        eq. 21–22 (optimal modification)

P solves P A_m + A_mᵀ P = −Q (Q = q_scale·I, scipy), Γ = γ I (γ = 50), ν = 0.1, and
c = −Bᵀ P A_m⁻¹ B > 0. Sign note: with eq. 21's sign convention (Θ̇ = +Γ Φ eᵀPB), the modification term
printed in eq. 22 would *add* energy; Nguyen's optimal control modification (ref. [24]) is a damping
term, which is what this implements (it shrinks Θ̂ along Φ in proportion to ν).

Regressor Φ (configurable): "linear" v, "quadratic" |v|·v (drag, eq. 4), "constant" 1 (wind / trim),
"thrust" (u_T + m g)/(m g) (thrust-model error δ·u_T from hover, made dimensionless so one γ suits all
terms and not collinear with the constant term — see ``_phi``; used on the vertical axis only, where
u_T is large and δ identifiable — see ``__init__``).
PI + Adaptive = I-MRAC without the state-dependent terms (constant + thrust only).

Projection (Lavretsky–Wise, per parameter): with f(θ) = ((1+ε) θ² − θmax²)/(ε θmax²), the update is
scaled by (1 − f) when f > 0 and it points outward, so |θ| never exceeds θmax (a hard clamp also guards
the discrete step). Adaptation stops while the output is saturated or the controller is frozen.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.control.base import GRAVITY, Vec3
from gcs.control.estimators.base import DisturbanceEstimator, StepContext
from gcs.control.gains import discretize, lyapunov_p

REGRESSOR_TERMS = ("linear", "quadratic", "constant", "thrust")


class AdaptiveEstimator(DisturbanceEstimator):
    """The adaptive part of MRAC / I-MRAC / PI + Adaptive; bind it to the feedback law it augments."""

    name = "adaptive"

    def __init__(self, mass_kg: float, *, gamma: float = 50.0, nu: float = 0.1, q_scale: float = 1.0,
                 regressor: tuple[str, ...] = REGRESSOR_TERMS, theta_max: dict[str, float] | None = None,
                 projection_epsilon: float = 0.1) -> None:
        super().__init__(mass_kg)
        for term in regressor:
            if term not in REGRESSOR_TERMS:
                raise ValueError(f"unknown regressor term {term!r} (known: {', '.join(REGRESSOR_TERMS)})")
        if not regressor:
            raise ValueError("the regressor needs at least one term")
        self.gamma = gamma
        self.nu = nu
        self.q_scale = q_scale
        self.regressor = tuple(regressor)
        bounds = {"linear": 3.0, "quadratic": 1.0, "constant": 0.5 * mass_kg * GRAVITY,
                  "thrust": 0.3 * mass_kg * GRAVITY}
        bounds.update(theta_max or {})
        self.theta_max = tuple(float(bounds[t]) for t in self.regressor)
        self.eps = projection_epsilon
        # the thrust-model error δ·u_T (eq. 4) acts along u_T, i.e. (in hover) vertically; on the
        # horizontal axes u_T is small and correlated with the disturbance itself, so a free
        # horizontal δ is not identifiable and drifts (it changes the loop gain). The thrust term is
        # therefore used on z only; horizontal δ·u_T is left to the constant term.
        self._k_thrust = self.regressor.index("thrust") if "thrust" in self.regressor else -1
        self._codes = tuple(REGRESSOR_TERMS.index(t) for t in self.regressor)
        self._inv_mg = 1.0 / (mass_kg * GRAVITY)
        n = len(self.regressor)
        self.theta = [[0.0] * n for _ in range(3)]       # Θ̂ per axis
        self.xm: list[list[float]] = [[], [], []]        # reference-model state per axis
        self._bound = False
        self._dt = -1.0
        self.last_error: Vec3 = (0.0, 0.0, 0.0)

    # -- model ------------------------------------------------------------------------------
    def bind(self, feedback) -> None:
        """Build the reference model, P and c from the feedback law's closed loop (eq. 18, 21)."""
        A_m, B_m, B = feedback.closed_loop()
        self.A_m, self.B_m, self.B = A_m, B_m, B
        self.P = lyapunov_p(A_m, self.q_scale)
        self.PB = tuple(float(c) for c in self.P @ B)
        self.c_mod = float(-(B @ self.P @ np.linalg.solve(A_m, B)))  # −Bᵀ P A_m⁻¹ B > 0
        self.order = A_m.shape[0]
        self._bound = True
        self._dt = -1.0
        self._cache: dict[float, tuple] = {}

    def _matrices(self, dt: float) -> None:
        inputs = np.column_stack([self.B_m, self.B])  # (r, u_ff)
        ad, bd = discretize(self.A_m, inputs, dt)
        # one row per model state: (Ad row..., Bd_r, Bd_ff), plain floats for the hot loop
        self._rows = tuple(tuple(float(c) for c in ad[a]) + (float(bd[a][0]), float(bd[a][1]))
                           for a in range(self.order))
        self._dt = dt

    def _propagate(self, xm: list[float], r: float, ff: float) -> list[float]:
        """X_m(k+1) = Ad X_m(k) + Bd [r, u_ff] (eq. 18, exact discretization)."""
        if self.order == 3:
            x0, x1, x2 = xm
            return [a0 * x0 + a1 * x1 + a2 * x2 + br * r + bf * ff for a0, a1, a2, br, bf in self._rows]
        x0, x1 = xm
        return [a0 * x0 + a1 * x1 + br * r + bf * ff for a0, a1, br, bf in self._rows]

    def _phi(self, v: float, u: float, axis: int = 2) -> list[float]:
        """Φ for one axis: v, |v|·v, 1, (u_T + m g)/(m g) (the last on z only), in the regressor's order.

        The thrust term is the thrust-model error δ·u_T (eq. 4) measured from hover: δ·u_T =
        −δ·m g + δ·(u_T + m g). The first part is a constant, already spanned by the "constant" term;
        with Φ_T = u_T/(m g) ≈ −1 in hover the two regressors were collinear and Γ = γI adapted
        their common direction at 2γ (the vertical limit cycle of MRAC in still air). The same
        function space, with the thrust term carrying only the thrust excursions."""
        values = (v, abs(v) * v, 1.0, u * self._inv_mg + 1.0 if axis == 2 else 0.0)
        return [values[c] for c in self._codes]

    # -- lifecycle --------------------------------------------------------------------------
    def _start(self, ctx: StepContext, fd0: Vec3) -> None:
        if not self._bound:
            self.bind(ctx.feedback)
        fb = ctx.feedback
        n = len(self.regressor)
        self.theta = [[0.0] * n for _ in range(3)]
        if "constant" in self.regressor:  # bumpless: start with the seed disturbance as the constant
            k = self.regressor.index("constant")
            for i in range(3):
                self.theta[i][k] = min(max(fd0[i], -self.theta_max[k]), self.theta_max[k])
        self.xm = [list(fb.state(ctx.meas, i)) for i in range(3)]
        self.estimate = self._estimate(ctx)

    def _resume(self, ctx: StepContext) -> None:
        fb = ctx.feedback
        self.xm = [list(fb.state(ctx.meas, i)) for i in range(3)]  # e = 0, Θ̂ kept
        self.estimate = self._estimate(ctx)

    def _estimate(self, ctx: StepContext) -> Vec3:
        v, u = ctx.meas.velocity_ned, ctx.u_applied
        out = []
        for i in range(3):
            phi = self._phi(v[i], u[i], i)
            out.append(sum(t * f for t, f in zip(self.theta[i], phi)))  # eq. 19
        return out[0], out[1], out[2]

    def _step(self, ctx: StepContext) -> Vec3:
        dt = ctx.dt
        if dt <= 0.0:
            return self.estimate
        if dt != self._dt:
            key = round(dt, 4)  # quantized + cached: jitter must not cost an expm per tick
            rows = self._cache.get(key)
            if rows is None:
                self._matrices(key)
                if len(self._cache) < 64:
                    self._cache[key] = self._rows
            else:
                self._rows = rows
            self._dt = dt
        fb, meas = ctx.feedback, ctx.meas
        v, u = meas.velocity_ned, ctx.u_applied
        adapt = not ctx.saturated
        g_dt = self.gamma * dt
        PB = self.PB
        leak = self.nu * self.c_mod
        eps = self.eps
        ff = fb.feedforward(ctx.ref)
        r = ctx.ref.position_ned
        out = [0.0, 0.0, 0.0]
        errors = [0.0, 0.0, 0.0]
        for i in range(3):
            x = fb.state(meas, i)
            xm = self.xm[i]
            e_pb = 0.0
            for j in range(self.order):
                e_pb += (x[j] - xm[j]) * PB[j]
            errors[i] = x[0] - xm[0]
            phi = self._phi(v[i], u[i], i)
            th = self.theta[i]
            fhat = 0.0
            for t_k, f_k in zip(th, phi):
                fhat += t_k * f_k
            common = e_pb - leak * fhat                                          # eq. 22
            if adapt and common == common:
                for k, f in enumerate(phi):
                    if f == 0.0:
                        continue  # no excitation, no update (e.g. the thrust term off z)
                    y = f * common
                    tk = th[k]
                    tmax = self.theta_max[k]
                    proj = ((1.0 + eps) * tk * tk - tmax * tmax) / (eps * tmax * tmax)
                    if proj > 0.0 and y * tk > 0.0:                              # Proj, eq. 21
                        y *= 1.0 - proj if proj < 1.0 else 0.0
                    tk += g_dt * y
                    th[k] = tmax if tk > tmax else (-tmax if tk < -tmax else tk)
                fhat = 0.0
                for t_k, f_k in zip(th, phi):
                    fhat += t_k * f_k
            out[i] = fhat                                                        # eq. 19–20
            # reference model to the next step (eq. 18), exact discretization
            ri = r[i]
            if ri == ri:
                self.xm[i] = self._propagate(xm, ri, ff[i])
        self.last_error = (errors[0], errors[1], errors[2])
        return out[0], out[1], out[2]

    def _projected(self, theta: float, y: float, k: int, g_dt: float) -> float:
        """One step of dθ/dt = γ Proj(θ, y) with the per-parameter bound θmax[k], then a hard clamp."""
        tmax = self.theta_max[k]
        eps = self.eps
        f = ((1.0 + eps) * theta * theta - tmax * tmax) / (eps * tmax * tmax)
        if f > 0.0 and y * theta > 0.0:
            y *= max(0.0, 1.0 - f)
        return min(max(theta + g_dt * y, -tmax), tmax)

    def parameters(self) -> list[list[float]]:
        """Θ̂ per axis (copies), in the regressor's order."""
        return [list(t) for t in self.theta]

    def key_gains(self) -> dict[str, float]:
        return {"gamma": self.gamma, "nu": self.nu, "q_scale": self.q_scale, "c_mod": getattr(self, "c_mod", math.nan)}
