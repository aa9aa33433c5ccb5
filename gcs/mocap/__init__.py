"""Motion capture into the ground station (seed 003's rig: OptiTrack poses on the station PC).

- :mod:`gcs.mocap.url`: ``natnet://HOST[:PORT]?body=NAME[&up=y|z]`` → :class:`MocapUrl`.
- :mod:`gcs.mocap.frames`: Motive's Y-up / Z-up frame → NED (PX4's external-vision guide).
- :mod:`gcs.mocap.natnet`: :class:`NatNetSource`, a NatNet client (the ``natnet`` package) that
  hands the station :class:`MocapPose` objects, one per mocap frame of the named rigid body.

The station (``GroundStation.attach_mocap``) steps its control loop on each arriving pose, closes the
position loop on it, forwards it to PX4 as ODOMETRY, and Holds when the poses stop.
"""

from gcs.mocap.frames import MocapPose, mocap_to_ned
from gcs.mocap.url import MocapUrl, parse_mocap_url

__all__ = ["MocapPose", "MocapUrl", "mocap_to_ned", "parse_mocap_url"]
