"""The vehicle's hover equilibrium and battery state of charge, in plain floats.

Same formulas as the kernel (plant_sim.battery, plant_sim.rotors) on the packed scalar
parameters P (:mod:`plant_sim.vehicle_layout`, as a list of floats), because callers ask every
control tick. Used by :class:`plant_sim.vehicle.SimVehicle` for ``reset(hovering=True)`` and
``hover_thrust_norm()``.
"""

from __future__ import annotations

import math

from plant_sim.vehicle_layout import (P_CAP_AS, P_CELL_EMPTY, P_CELL_FULL, P_CELLS, P_EFF, P_FAC, P_FAC_AP, P_G,
                                      P_IND, P_MASS, P_RPACK, P_TMAX, P_VREF, P_AVI)


def state_of_charge(P: list[float], charge_As: float) -> float:
    """State of charge 0..1 after drawing ``charge_As`` (A·s) from the full pack."""
    return min(max(1.0 - charge_As / P[P_CAP_AS], 0.0), 1.0)


def hover_equilibrium(P: list[float], charge_As: float) -> tuple[float, float, float, float]:
    """(thrust_norm, motor command, voltage V, current A) for level hover in still air with
    ``charge_As`` (A·s) drawn from the pack; thrust_norm is what the autopilot's THR_MDL_FAC maps to
    the motor command (0..1)."""
    T_each = P[P_MASS] * P[P_G] / 4.0
    p_el = 4.0 * T_each * math.sqrt(T_each) * P[P_IND] / P[P_EFF] + P[P_AVI]   # battery.py
    soc = state_of_charge(P, charge_As)
    emf = P[P_CELLS] * (P[P_CELL_EMPTY] + (P[P_CELL_FULL] - P[P_CELL_EMPTY]) * soc)
    disc = emf * emf - 4.0 * P[P_RPACK] * p_el
    v = 0.5 * (emf + math.sqrt(disc)) if disc >= 0.0 else 0.5 * emf
    y = T_each / (P[P_TMAX] * (v / P[P_VREF]) ** 2)          # normalized thrust on the true curve
    f = P[P_FAC]
    if f < 1e-9:
        u = y
    else:
        b = 1.0 - f
        u = (-b + math.sqrt(b * b + 4.0 * f * y)) / (2.0 * f)   # motor command (true curve)
    u = min(u, 1.0)
    f_ap = P[P_FAC_AP]
    t_norm = f_ap * u * u + (1.0 - f_ap) * u   # what the autopilot's THR_MDL_FAC maps to u
    return t_norm, u, v, p_el / v
