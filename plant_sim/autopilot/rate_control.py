"""PX4-like body-rate PID (mc_rate_control structure) producing normalized torques (−1..1).

  τ_n = K_P ⊙ e + ∫ + (−K_D ⊙ ω̇_measured) + K_FF ⊙ ω_sp,   e = ω_sp − ω      (body FRD)
The derivative acts on the measured (filtered) angular acceleration, not on the error, so setpoint
steps do not kick. The integrator grows with a factor max(0, 1 − (e/400°/s)²), is limited to
±INT_LIM, and is frozen in the direction in which the mixer saturates, and entirely while landed.
"""

from __future__ import annotations

import math

from numba import njit

_I_FACTOR_RATE = math.radians(400.0)  # rad/s, PX4's integrator attenuation scale


@njit(cache=True)
def rate_pid(p, q, r, sp_p, sp_q, sp_r, acc, integ, sat_pos, sat_neg, landed, h, kp, ki, kd, kff, int_lim,
             out):
    """One rate-controller update; writes normalized torques to ``out`` (3,) and updates ``integ``.

    acc: (3,) measured angular acceleration, rad/s²; sat_pos/sat_neg: (3,) nonzero where the
    allocator could not deliver more/less torque on that axis; h: time step, s.
    """
    rate = (p, q, r)
    sp = (sp_p, sp_q, sp_r)
    for i in range(3):
        e = sp[i] - rate[i]
        out[i] = kp[i] * e + integ[i] - kd[i] * acc[i] + kff[i] * sp[i]
        if not landed:
            ei = e
            if sat_pos[i] != 0.0 and ei > 0.0:
                ei = 0.0
            if sat_neg[i] != 0.0 and ei < 0.0:
                ei = 0.0
            f = ei / _I_FACTOR_RATE
            f = 1.0 - f * f
            if f < 0.0:
                f = 0.0
            v = integ[i] + f * ki[i] * ei * h
            if v > int_lim[i]:
                v = int_lim[i]
            elif v < -int_lim[i]:
                v = -int_lim[i]
            if math.isfinite(v):
                integ[i] = v
