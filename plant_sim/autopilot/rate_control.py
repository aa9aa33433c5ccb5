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
#: PX4's parameter range for MC_*RATE_MAX (mc_att_control_params: max 1800 deg/s); a rate limit set
#: above it (PARAM_SET of an absurd value) is capped here
RATE_MAX_CEILING = math.radians(1800.0)


@njit(cache=True)
def limit_rate_setpoint(sp_p, sp_q, sp_r, rate_max):
    """Clamp a body-rate setpoint (FRD, rad/s) per axis to ±min(rate_max, RATE_MAX_CEILING).

    PX4 limits the attitude controller's output, yaw feed-forward included, at MC_*RATE_MAX
    (mc_att_control AttitudeControl::update). Offboard rate setpoints (SET_ATTITUDE_TARGET with the
    attitude ignored) reach PX4's rate PID unclamped (MulticopterRateControl takes
    vehicle_rates_setpoint as is); the sim clamps them at the same MC_*RATE_MAX, so that no setpoint,
    however large (1e30), asks for more than the vehicle's stated envelope. Torque beyond what the
    rotors give is cut by the mixer's saturation in any case. NaN axes become 0.
    """
    return (_clamp_axis(sp_p, rate_max[0]), _clamp_axis(sp_q, rate_max[1]), _clamp_axis(sp_r, rate_max[2]))


@njit(cache=True, inline="always")
def _clamp_axis(v, lim):
    if not lim <= RATE_MAX_CEILING:
        lim = RATE_MAX_CEILING
    if v != v:
        return 0.0
    return lim if v > lim else (-lim if v < -lim else v)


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
