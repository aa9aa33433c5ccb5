"""The onboard attitude torque observer's selection and restart (Python side of the kernel's observers).

The kernel (plant_sim.vehicle_kernel) runs the observer whose code ``flags[F_ESO]`` holds
(plant_sim.autopilot.attitude_eso.ATTITUDE_OBSERVERS: 0 none, 1 eso, 2 ndo/reso, 3 ftndo, 4 fxtndo,
5 ftsdo); this module maps names to codes and puts an observer's state at rest on the body rates.
"""

from __future__ import annotations

import math

import numpy as np

from plant_sim.autopilot.attitude_eso import ATTITUDE_OBSERVERS


def observer_code(name: str) -> int:
    """The kernel code of the observer called ``name`` (ValueError for an unknown name)."""
    if name not in ATTITUDE_OBSERVERS:
        raise ValueError(f"unknown attitude observer {name!r} (known: {', '.join(ATTITUDE_OBSERVERS)})")
    return ATTITUDE_OBSERVERS[name]


def observer_name(code: int) -> str:
    """The (first) name of observer ``code``; "none" for 0 or an unknown code."""
    for name, c in ATTITUDE_OBSERVERS.items():
        if c == code:
            return name
    return "none"


def restart_observer(code: int, eso: np.ndarray, omega_frd: np.ndarray, eso_l2: float) -> None:
    """Observer state ``eso`` (in place) at rest on the body rates ``omega_frd`` (rad/s, FRD): no
    disturbance estimated yet. ``eso_l2`` is the packed P_ESO_L2 gain (its square root is the
    NDO/FTNDO gain w, 1/s)."""
    eso[:] = 0.0
    if code == 1:
        eso[:3] = omega_frd
    elif code == 2 or code == 3:
        w = math.sqrt(eso_l2)
        eso[:3] = -w * omega_frd        # z = d̂ − L ω with d̂ = 0
    elif code == 4:
        eso[:3] = omega_frd
    elif code == 5:
        eso[9] = math.nan                   # no previous 50 Hz sample yet
