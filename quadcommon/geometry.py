"""Physical constants and small geometry helpers of the project's conventions, defined once.

World frame NED (z down), quaternions ``(w, x, y, z)`` rotating body FRD → NED, SI units. Plain
Python floats, standard library only: the station's control step, PX4's algorithms in :mod:`px4lib`
and the simulator all import from here. Numba kernels may import the float constants too (a module
global is frozen into the kernel when it is compiled).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

GRAVITY = 9.80665
"""Standard gravity, m/s² (PX4's CONSTANTS_ONE_G; the g of G = [0 0 g]ᵀ in NED)."""

Vec3 = tuple[float, float, float]
"""A 3-vector as a plain float tuple, ``(x, y, z)``."""


def quaternion_to_euler(q: Sequence[float]) -> tuple[float, float, float]:
    """(w, x, y, z) body → NED → (roll, pitch, yaw) in rad, ZYX convention (MAVLink ATTITUDE)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_to_euler_deg(q: Sequence[float] | None) -> tuple[float, float, float] | None:
    """:func:`quaternion_to_euler` in degrees, ``None`` for an unknown attitude (``q`` None)."""
    if q is None:
        return None
    roll, pitch, yaw = quaternion_to_euler(q)
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def yaw_of(q: Sequence[float]) -> float:
    """Heading (rad, NED) of a (w, x, y, z) body → NED quaternion."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


__all__ = ["GRAVITY", "Vec3", "quaternion_to_euler", "quaternion_to_euler_deg", "yaw_of"]
