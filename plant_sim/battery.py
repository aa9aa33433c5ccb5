"""Battery: open-circuit voltage falling linearly with charge used, series resistance sag.

Electrical power of the rotors from momentum theory (ideal induced power of a rotor of disc area
A = π r² at thrust T is T^1.5 / sqrt(2 ρ A)), divided by a lumped efficiency, plus avionics:
  P = Σ T_i^1.5 / (η sqrt(2 ρ A)) + P_avionics.
With open-circuit voltage E and pack resistance R the terminal voltage solves V = E − R P / V:
  V = (E + sqrt(E² − 4 R P)) / 2,   I = P / V.
So the same motor command gives less thrust as the battery drains or the load rises (seed 003's
P_V, Assumption 1: thrust depends on duty cycle *and* battery voltage).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def open_circuit_voltage(charge_used_As, capacity_As, cells, cell_full_V, cell_empty_V):
    """Pack open-circuit voltage, V: linear in state of charge, held at empty below 0 %."""
    soc = 1.0 - charge_used_As / capacity_As
    if soc < 0.0:
        soc = 0.0
    elif soc > 1.0:
        soc = 1.0
    return cells * (cell_empty_V + (cell_full_V - cell_empty_V) * soc)


@njit(cache=True, inline="always")
def electrical_power(T, induced_power_coeff, efficiency, avionics_W):
    """Electrical power drawn, W, for rotor thrusts T (N): Σ T^1.5 · c / η + P_avionics."""
    p = 0.0
    for i in range(4):
        if T[i] > 0.0:
            p += T[i] * math.sqrt(T[i])
    return p * induced_power_coeff / efficiency + avionics_W


@njit(cache=True, inline="always")
def terminal_voltage(emf_V, resistance_ohm, power_W):
    """Terminal voltage, V, of a source with EMF E and resistance R delivering power P."""
    disc = emf_V * emf_V - 4.0 * resistance_ohm * power_W
    if disc < 0.0:  # beyond the maximum power point: collapse to E/2
        return 0.5 * emf_V
    return 0.5 * (emf_V + math.sqrt(disc))


def induced_power_coeff(air_density_kgpm3: float, rotor_radius_m: float) -> float:
    """1 / sqrt(2 ρ A): ideal hover power per T^1.5, W/N^1.5 (momentum theory)."""
    area = math.pi * rotor_radius_m ** 2
    return 1.0 / math.sqrt(2.0 * air_density_kgpm3 * area)
