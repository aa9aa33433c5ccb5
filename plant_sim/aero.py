"""Aerodynamic force and torque on the air-relative velocity (what the wind does to the vehicle).

With v_a = v − w (vehicle velocity minus wind, world NED) and b = Rᵀ v_a (body FRD):
- body drag, linear + quadratic:   F_drag = −(k_lin + k_quad ‖b‖) ⊙ b                 (N, body)
- rotor H-force (induced drag / blade flapping), per rotor ∝ rotor speed × in-plane air velocity:
  F_H = −k_H Σ_i (ω_i/ω_max) (b_x, b_y, 0),  ω_i/ω_max = sqrt(T_i / T_max)          (N, body)
- torque about the CoM from a centre of pressure at r_cp: τ = r_cp × (F_drag + F_H)  (N·m, body)
- rotor flapping moment (optional, RotorPy-style): M_flap = −k_flap Σ_i (ω_i/ω_max) (b × e₃) (N·m, body):
  the discs tilt away from the relative wind and roll/pitch the vehicle downwind
The world-frame force R (F_drag + F_H) is the disturbance F_drag(v, v_wind) of seed 003 eq. 4.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def aero_wrench(R, vax, vay, vaz, T, drag_lin, drag_quad, rotor_drag_coeff, max_thrust_N, cop, flap_coeff):
    """Aerodynamic force (world NED, N) and torque (body FRD, N·m) for air-relative velocity v_a (NED).

    Returns (Fx, Fy, Fz, τx, τy, τz).
    """
    # body-frame air velocity b = Rᵀ v_a
    bx = R[0, 0] * vax + R[1, 0] * vay + R[2, 0] * vaz
    by = R[0, 1] * vax + R[1, 1] * vay + R[2, 1] * vaz
    bz = R[0, 2] * vax + R[1, 2] * vay + R[2, 2] * vaz
    speed = math.sqrt(bx * bx + by * by + bz * bz)
    fx = -(drag_lin[0] + drag_quad[0] * speed) * bx
    fy = -(drag_lin[1] + drag_quad[1] * speed) * by
    fz = -(drag_lin[2] + drag_quad[2] * speed) * bz
    s = 0.0
    if rotor_drag_coeff > 0.0 or flap_coeff > 0.0:
        for i in range(4):
            if T[i] > 0.0:
                s += math.sqrt(T[i] / max_thrust_N)
    fx -= rotor_drag_coeff * s * bx
    fy -= rotor_drag_coeff * s * by
    tx = cop[1] * fz - cop[2] * fy - flap_coeff * s * by      # b × e₃ = (b_y, −b_x, 0)
    ty = cop[2] * fx - cop[0] * fz + flap_coeff * s * bx
    tz = cop[0] * fy - cop[1] * fx
    wx = R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz
    wy = R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz
    wz = R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz
    return wx, wy, wz, tx, ty, tz

