"""Mocap frames → NED, with PX4's external-vision conventions.

PX4's guide ("Using Vision or Motion Capture Systems for Position Estimation", reference frames)
for OptiTrack's default Y-up frame (x forward, y up, z right): ``x_mav = x_mocap, y_mav = z_mocap,
z_mav = −y_mocap`` and the quaternion ``q_mav = (q_w, q_x, q_z, −q_y)``. A Z-up setup (x forward,
y left, z up) maps as ``(x, −y, −z)``, quaternion ``(q_w, q_x, −q_y, −q_z)``. Both are proper
rotations of the axes, so the body axes of a rigid body defined in the same frame become FRD and
the quaternion stays body → world, as MAVLink wants it. The world x axis is the mocap's x (PX4 calls
such a frame LOCAL_FRD: its heading is not north).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MocapPose:
    """One rigid-body pose from the mocap, already in NED (m) with q (w, x, y, z) body FRD → world.

    ``t`` the mocap's own capture timestamp (s, its clock), ``received`` the station clock at
    arrival, ``frame`` the mocap frame number, ``valid`` its tracking flag."""

    t: float
    received: float
    position_ned: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    frame: int = 0
    valid: bool = True


def mocap_to_ned(pos, quat_xyzw, up: str = "y"):
    """(position xyz, quaternion xyzw) in Motive's frame → (position NED, q_wxyz body FRD → NED)."""
    x, y, z = (float(v) for v in pos)
    qx, qy, qz, qw = (float(v) for v in quat_xyzw)
    if up == "y":
        return (x, z, -y), (qw, qx, qz, -qy)
    if up == "z":
        return (x, -y, -z), (qw, qx, -qy, -qz)
    raise ValueError(f"up must be 'y' or 'z' (got {up!r})")
