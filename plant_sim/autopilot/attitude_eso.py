"""Attitude extended state observer (seed 003 Table V: "PI_pos + ESO_att", inertia known).

The position ESO of seed 003 eq. 14 applied to the rotational dynamics, one axis per body rate:
  ω̂̇ = J⁻¹(τ_model − ω × Jω) + d̂ + L₁ (ω − ω̂)
  d̂̇ = L₂ (ω − ω̂)
with both observer poles at −2π f (L₁ = 2·2πf, L₂ = (2πf)², the seed 003 eq. 16 rule for an order-2
observer). d̂ is the unmodelled angular acceleration; the torque disturbance estimate is τ̂_d = J d̂
(body FRD, N·m), and the autopilot subtracts it from its torque command (u_d = −τ̂_d, seed 003 eq. 15
analogue). τ_model is the torque the autopilot expects from its motor commands through a model of
the ESC lag, so the observer does not mistake the actuator's delay for a disturbance.
"""

from __future__ import annotations

import math

from numba import njit

from plant_sim.dynamics import angular_acceleration


def eso_gains(bandwidth_hz: float) -> tuple[float, float]:
    """(L₁ in 1/s, L₂ in 1/s²) placing both poles at −2π f."""
    w = 2.0 * math.pi * bandwidth_hz
    return 2.0 * w, w * w


@njit(cache=True)
def eso_update(eso, wx, wy, wz, tx, ty, tz, J, Jinv, l1, l2, h):
    """One explicit step of the observer. eso = [ω̂ (3), d̂ (3)] updated in place; τ in N·m."""
    ax, ay, az = angular_acceleration(wx, wy, wz, tx, ty, tz, J, Jinv)   # Euler's equation, as in the plant
    e0 = wx - eso[0]
    e1 = wy - eso[1]
    e2 = wz - eso[2]
    eso[0] += h * (ax + eso[3] + l1 * e0)
    eso[1] += h * (ay + eso[4] + l1 * e1)
    eso[2] += h * (az + eso[5] + l1 * e2)
    eso[3] += h * l2 * e0
    eso[4] += h * l2 * e1
    eso[5] += h * l2 * e2


@njit(cache=True)
def eso_torque_estimate(eso, J):
    """τ̂_d = J d̂, body FRD, N·m."""
    return (J[0, 0] * eso[3] + J[0, 1] * eso[4] + J[0, 2] * eso[5],
            J[1, 0] * eso[3] + J[1, 1] * eso[4] + J[1, 2] * eso[5],
            J[2, 0] * eso[3] + J[2, 1] * eso[4] + J[2, 2] * eso[5])
