"""MRAC's constant feedback part (seed 003 eq. 17): u_t = λ r − K X − m G.

Assumption 2 (mass known) makes the linear part certain, so λ and K are constant and come from the
reference model (eq. 18, A_m = A − BK, B_m = λB + E): without the integrator a second-order model
with the PI step time (``MracFeedback``), with it the PI's third-order model (``IMracFeedback``,
"Integral MRAC", Table II). The adaptive part lives in gcs.control.estimators.adaptive.
"""

from __future__ import annotations

from gcs.control.feedback.pi import PiFeedback
from gcs.control.gains import PdGains, PiGains


class MracFeedback(PiFeedback):
    """Eq. 17 with X = [p, v]: a P-D law whose closed loop is the 2nd-order reference model."""

    name = "mrac"

    def __init__(self, mass_kg: float, gains: PdGains) -> None:
        super().__init__(mass_kg, gains)


class IMracFeedback(PiFeedback):
    """Eq. 17 with X = [p, v, s]: the PI law; its closed loop is the 3rd-order reference model."""

    name = "imrac"

    def __init__(self, mass_kg: float, gains: PiGains, integrator_limit_N: float = 10.0) -> None:
        super().__init__(mass_kg, gains, integrator_limit_N)
