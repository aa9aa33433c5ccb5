"""Fuzzy logic system disturbance estimator with fuzzy basis functions (seed 001 eq. 49–57).

Singleton fuzzification, product inference and centre-average defuzzification (eq. 49) with one
input per axis, the velocity tracking error e_i = v_i − v_ref,i (eq. 52–53), give the fuzzy basis
functions (eq. 50); the input e_i is the same surface as the RBFNN's (gcs.control.estimators.rbfnn)

    h_l(e) = μ_l(e) / Σ_k μ_k(e),   μ_l(e) = exp(−(e − χ_l)² / (2ς))   (Gaussian membership functions)
    d̂_i = ϑ̂_iᵀ h(e_i)                                                               eq. 54
    dϑ̂_i/dt = k₁ (e_i h(e_i) − k₂ ϑ̂_i)                                              eq. 56

Rules "if e_i is Ψ_l then d_i is ϑ_l" with 5 fuzzy sets (NB, NS, ZE, PS, PB) evenly over
±``span_mps``. Parameters: the same stated rule as the RBFNN (gcs.control.estimators.rbfnn): the
small-error gain k₁‖h(0)‖² = p², leakage k₁k₂ = p/10, p = the paired PI's real pole.
"""

from __future__ import annotations

import math

from gcs.control.estimators.rbfnn import BasisAdaptiveEstimator
from gcs.control.plugins import register_estimator


@register_estimator("fls", input_model=False)
class FuzzyLogicEstimator(BasisAdaptiveEstimator):
    name = "fls"

    def basis(self, e: float) -> list[float]:
        two_s = 2.0 * self.width
        mu = [math.exp(-(e - c) * (e - c) / two_s) for c in self.centers]
        total = sum(mu)
        if not total > 0.0:   # far outside the universe of discourse: the outermost set fires
            mu = [0.0] * len(self.centers)
            mu[0 if e < 0 else -1] = 1.0
            total = 1.0
        return [x / total for x in mu]

    @classmethod
    def from_config(cls, est, ctx) -> "FuzzyLogicEstimator":
        """``kind = "fls"``: centers (fuzzy sets, 5), span_mps (0.5), adapt_hz (default: the PI's pole)."""
        adapt = est.positive("adapt_hz") if est.has("adapt_hz") else None
        c = est.number("surface_per_s", min=0.0) if est.has("surface_per_s") else None
        return cls(ctx.mass_kg, est.integer("centers", 5, min=2, max=41), est.positive("span_mps", 0.5), adapt, c)
