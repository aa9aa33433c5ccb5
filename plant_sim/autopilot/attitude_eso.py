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


# -- the selectable torque observers (``attitude_observer``) ----------------------------------------
# Every observer keeps the same state layout, so the kernel and the compensation are shared:
#   obs[0:3] ω̂ or auxiliary z, obs[3:6] d̂ (angular acceleration; τ̂_d = J d̂), obs[6:9] a second
#   integral state, obs[9:12] the rates at the previous sample, obs[12:15] accumulated model
#   acceleration, obs[15] a step counter. All at the ESO's bandwidth f (eso_bandwidth_hz, w = 2π f).
OBSERVER_STATE = 16
ATTITUDE_OBSERVERS = {"none": 0, "eso": 1, "ndo": 2, "reso": 2, "ftndo": 3, "fxtndo": 4, "ftsdo": 5}
"""``attitude_observer`` names → kernel codes. eso: the order-2 ESO above (= seed 001 eq. 30);
ndo / reso: seed 001 eq. 5 = eq. 24 (the same filter), L = w; ftndo: seed 001 eq. 11 (ref. [62]),
l₃ = w, l₄ = w·(1 rad/s²)^0.2, ϱ = 0.8, d̃ from the rate difference of the step; fxtndo: seed 001
eq. 16 as the two-state fixed-time observer of gcs/control/estimators/fxtndo.py (α 0.8 / 1.2,
e₀ = 0.05 rad/s); ftsdo: seed 000 eq. 6 + 9–10, the torque half of the SE(3) observer at 50 Hz
(λ = 1, r = 9/7, on τ in N·m, held between its 20 ms samples)."""


@njit(cache=True)
def _sig(x, a):
    if x == 0.0:
        return 0.0
    return math.copysign(abs(x) ** a, x)


@njit(cache=True)
def observer_update(kind, obs, wx, wy, wz, tx, ty, tz, J, Jinv, l1, l2, h):
    """One physics step of torque observer ``kind`` (ATTITUDE_OBSERVERS); τ = the modelled torque."""
    if kind == 1:
        eso_update(obs, wx, wy, wz, tx, ty, tz, J, Jinv, l1, l2, h)
        return
    ax, ay, az = angular_acceleration(wx, wy, wz, tx, ty, tz, J, Jinv)
    w = math.sqrt(l2)
    if kind == 2:      # reduced-order ESO / NDO: ż = −L(d̂ + a), d̂ = z + L ω
        a = (ax, ay, az)
        om = (wx, wy, wz)
        for i in range(3):
            obs[i] += -h * w * (obs[3 + i] + a[i])
            obs[3 + i] = obs[i] + w * om[i]
        return
    if kind == 3:      # finite-time NDO (seed 001 eq. 11): d̂ = z + l₃ω + l₄ ∫ sig^ϱ(d̃)
        a = (ax, ay, az)
        om = (wx, wy, wz)
        l4 = w   # l₃ d₀^(1−ϱ) with d₀ = 1 rad/s²
        first = obs[15] == 0.0
        for i in range(3):
            if not first:
                d_meas = (om[i] - obs[9 + i]) / h - a[i]
                obs[6 + i] += h * _sig(d_meas - obs[3 + i], 0.8)
            obs[i] += -h * w * (obs[3 + i] + a[i])
            obs[3 + i] = obs[i] + w * om[i] + l4 * obs[6 + i]
            obs[9 + i] = om[i]
        obs[15] = 1.0
        return
    if kind == 4:      # fixed-time NDO: ω̂̇ = a + d̂ + φ₁(ω − ω̂), d̂̇ = φ₂(ω − ω̂)
        a = (ax, ay, az)
        om = (wx, wy, wz)
        e0 = 0.05
        k1 = 2.0 * w / 3.0
        k2 = w * w / 3.0
        for i in range(3):
            x = (om[i] - obs[i]) / e0
            p1 = k1 * e0 * (_sig(x, 0.8) + x + _sig(x, 1.2))
            p2 = k2 * e0 * (_sig(x, 0.6) + x + _sig(x, 1.4))
            obs[i] += h * (a[i] + obs[3 + i] + p1)
            obs[3 + i] += h * p2
        return
    if kind == 5:      # seed 000 FTSDO, torque half, 50 Hz
        n50 = int(0.02 / h + 0.5)
        obs[12] += ax
        obs[13] += ay
        obs[14] += az
        obs[15] += 1.0
        if obs[15] < n50:
            return
        if obs[9] != obs[9]:   # first sample: only remember the rates
            obs[9], obs[10], obs[11] = wx, wy, wz
        else:
            H = obs[15] * h
            ex = (wx - obs[9]) / H - obs[12] / obs[15]
            ey = (wy - obs[10]) / H - obs[13] / obs[15]
            ez = (wz - obs[11]) / H - obs[14] / obs[15]
            # χ_k = J (ω_{k+1} − ω_k)/H − τ_model (N·m), e_k = χ̂_k − χ_k (eq. 6–7)
            cx = J[0, 0] * ex + J[0, 1] * ey + J[0, 2] * ez
            cy = J[1, 0] * ex + J[1, 1] * ey + J[1, 2] * ez
            cz = J[2, 0] * ex + J[2, 1] * ey + J[2, 2] * ez
            hx = J[0, 0] * obs[3] + J[0, 1] * obs[4] + J[0, 2] * obs[5]
            hy = J[1, 0] * obs[3] + J[1, 1] * obs[4] + J[1, 2] * obs[5]
            hz = J[2, 0] * obs[3] + J[2, 1] * obs[4] + J[2, 2] * obs[5]
            e1, e2, e3 = hx - cx, hy - cy, hz - cz
            q = (e1 * e1 + e2 * e2 + e3 * e3) ** (1.0 - 7.0 / 9.0)
            D = (q - 1.0) / (q + 1.0)                       # eq. 10, λ = 1, r = 9/7
            nx, ny, nz = cx + D * e1, cy + D * e2, cz + D * e3   # eq. 9 (N·m)
            obs[3] = Jinv[0, 0] * nx + Jinv[0, 1] * ny + Jinv[0, 2] * nz
            obs[4] = Jinv[1, 0] * nx + Jinv[1, 1] * ny + Jinv[1, 2] * nz
            obs[5] = Jinv[2, 0] * nx + Jinv[2, 1] * ny + Jinv[2, 2] * nz
            obs[9], obs[10], obs[11] = wx, wy, wz
        obs[12] = 0.0
        obs[13] = 0.0
        obs[14] = 0.0
        obs[15] = 0.0
        return
