"""Before an offboard flight: the readiness checks, and the EKF origin for a vehicle without GPS.

:func:`preflight_problems` reads the link's vehicle state (``gcs.link.state``: message ages in
station-clock seconds, position NED m, battery V and fraction) against the
:class:`gcs.offboard_types.SessionConfig` limits. :class:`GlobalOrigin` sends
SET_GPS_GLOBAL_ORIGIN (lat/lon degrees, altitude m AMSL) to a vehicle whose SYS_STATUS shows no GPS,
once a second until its HOME_POSITION shows it took it (PX4 EKF2 with external vision: the mocap rig).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from gcs.offboard_types import SEV_INFO, SessionConfig

MAV_SYS_STATUS_SENSOR_GPS = 32


def preflight_problems(vehicle, config: SessionConfig, now: float) -> list[str]:
    """Reasons ``vehicle`` (the link's vehicle state) is not ready for an offboard flight (empty = ready)."""
    c, v = config, vehicle
    problems = []
    if v.age("heartbeat", now) > 3.0:
        problems.append("no vehicle heartbeat")
    if v.age("position", now) > c.max_telemetry_age_s:
        problems.append("no fresh LOCAL_POSITION_NED")
    elif v.position_ned is None or not all(math.isfinite(x) and abs(x) < 1e4 for x in v.position_ned):
        problems.append("position invalid")
    if v.age("attitude", now) > c.max_telemetry_age_s:
        problems.append("no fresh attitude")
    if v.battery_v is not None and c.min_battery_v > 0 and v.battery_v < c.min_battery_v:
        problems.append(f"battery {v.battery_v:.2f} V below {c.min_battery_v:.2f} V")
    if v.battery_remaining is not None and v.battery_remaining < c.min_battery_fraction:
        problems.append(f"battery {100 * v.battery_remaining:.0f}% below {100 * c.min_battery_fraction:.0f}%")
    return problems


class GlobalOrigin:
    """The EKF origin given to a vehicle without GPS; ``origin`` (lat°, lon°, m AMSL) or None: never."""

    def __init__(self, origin: tuple[float, float, float] | None) -> None:
        self.origin = origin
        self.done = origin is None      # nothing (more) to do
        self._next_t = -math.inf        # station-clock s of the next send

    def step(self, now: float, link, event: Callable[[int, str], None]) -> None:
        """Send the origin when due (``link``: the station's MAVLink link; ``event(severity, text)``)."""
        v = link.state
        if self.done or not v.has("sys_status") or now < self._next_t:
            return
        if v.sensors_present & MAV_SYS_STATUS_SENSOR_GPS or v.has("home"):
            self.done = True
            return
        lat, lon, alt = self.origin  # type: ignore[misc]
        mav = link.mav
        link.send(mav.set_gps_global_origin_encode(link.target_system, int(round(lat * 1e7)),
                                                   int(round(lon * 1e7)), int(round(alt * 1000)), 0))
        if self._next_t == -math.inf:
            event(SEV_INFO, f"vehicle has no GPS: EKF origin set to {lat:.6f}, {lon:.6f}, {alt:.1f} m")
        self._next_t = now + 1.0
