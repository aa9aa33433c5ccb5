"""The simulated PX4's navigator: the global reference (EKF origin), the mission store, and the
straight-line legs the AUTO modes fly with the onboard position controller.

What PX4 does and this module imitates (PX4-Autopilot src/modules/navigator, lib/geo):
- Global ↔ local NED through an azimuthal equidistant projection about the EKF origin
  (``lib/geo`` MapProjection, Earth radius 6371 km).
- A mission is a list of MAVLink mission items (MISSION_ITEM_INT fields); navigation items
  (WAYPOINT, TAKEOFF, LAND, RETURN_TO_LAUNCH, LOITER_UNLIM, LOITER_TIME) move the vehicle,
  DO_CHANGE_SPEED changes the cruise speed, other DO items are skipped. A waypoint is reached
  inside its acceptance radius (param2, else NAV_ACC_RAD) and NAV_MC_ALT_RAD vertically, then
  held for its hold time (param1).
- A leg is flown as a setpoint that moves along the straight line at the cruise speed, with
  acceleration-limited speed up and slow down (MPC_ACC_HOR / MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX) and
  the velocity as feed-forward, vertical speed within MPC_Z_VEL_MAX_UP/DN. PX4's jerk-limited
  trajectory generator (AutoLineSmoothVel) is smoother; the sim's legs are constant-acceleration.

Frames NED, SI units; latitude/longitude in degrees, altitudes in m AMSL unless named ``rel``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

EARTH_RADIUS_M = 6371000.0  # PX4 CONSTANTS_RADIUS_OF_EARTH

#: PX4 SITL's default home (Zurich, PX4_HOME_LAT/LON/ALT)
SITL_HOME = (47.397742, 8.545594, 488.0)

# MAV_CMD values used by missions
CMD_WAYPOINT = 16
CMD_LOITER_UNLIM = 17
CMD_LOITER_TIME = 19
CMD_RETURN_TO_LAUNCH = 20
CMD_LAND = 21
CMD_TAKEOFF = 22
CMD_DO_CHANGE_SPEED = 178
NAV_COMMANDS = frozenset({CMD_WAYPOINT, CMD_LOITER_UNLIM, CMD_LOITER_TIME, CMD_RETURN_TO_LAUNCH, CMD_LAND,
                          CMD_TAKEOFF})
SUPPORTED_COMMANDS = NAV_COMMANDS | {CMD_DO_CHANGE_SPEED, 206, 203, 2000, 2001, 205, 200, 201, 178, 183, 184,
                                     115, 112, 189, 530, 1000, 1001}  # DO_*/camera/gimbal items: skipped

# MAV_FRAME values of mission items
FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
GLOBAL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
ACCEPTED_FRAMES = GLOBAL_FRAMES | {FRAME_MISSION}


# --------------------------------------------------------------------------------------------
# global reference
@dataclass(frozen=True)
class GlobalOrigin:
    """The EKF origin: the global position of local NED (0, 0, 0)."""

    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL

    def to_global(self, ned) -> tuple[float, float, float]:
        """Local NED (m) → (lat°, lon°, alt m AMSL), azimuthal equidistant (PX4 MapProjection)."""
        x, y = float(ned[0]) / EARTH_RADIUS_M, float(ned[1]) / EARTH_RADIUS_M
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        c = math.hypot(x, y)
        if c > 1e-12:
            sin_c, cos_c = math.sin(c), math.cos(c)
            lat = math.asin(max(-1.0, min(1.0, cos_c * math.sin(lat0) + x * sin_c * math.cos(lat0) / c)))
            lon = lon0 + math.atan2(y * sin_c, c * math.cos(lat0) * cos_c - x * math.sin(lat0) * sin_c)
        else:
            lat, lon = lat0, lon0
        return math.degrees(lat), math.degrees(lon), self.alt_m - float(ned[2])

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float | None = None) -> tuple[float, float, float]:
        """(lat°, lon°, alt m AMSL) → local NED (m); z is NaN when ``alt_m`` is None."""
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        cos_dlon = math.cos(lon - lon0)
        arg = max(-1.0, min(1.0, math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon))
        c = math.acos(arg)
        k = c / math.sin(c) if abs(c) > 1e-12 else 1.0
        north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon) * EARTH_RADIUS_M
        east = k * math.cos(lat) * math.sin(lon - lon0) * EARTH_RADIUS_M
        return north, east, (math.nan if alt_m is None else self.alt_m - alt_m)


# --------------------------------------------------------------------------------------------
# missions
@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT as stored (x/y are degE7 in global frames, as on the wire)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    def fields(self, target_system: int, target_component: int) -> tuple:
        """MISSION_ITEM_INT fields in declaration order."""
        return (target_system, target_component, self.seq, self.frame, self.command, self.current,
                self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x, self.y,
                self.z, self.mission_type)


def check_item(item: MissionItem) -> str:
    """Why PX4 would refuse this item in an upload ('' = fine): MAV_MISSION_RESULT name."""
    if item.command not in SUPPORTED_COMMANDS:
        return "MAV_MISSION_UNSUPPORTED"
    if item.command in NAV_COMMANDS and item.command != CMD_RETURN_TO_LAUNCH:
        if item.frame not in ACCEPTED_FRAMES:
            return "MAV_MISSION_UNSUPPORTED_FRAME"
        if item.frame in GLOBAL_FRAMES and not (
                -90e7 <= item.x <= 90e7 and -180e7 <= item.y <= 180e7 and math.isfinite(item.z)):
            return "MAV_MISSION_INVALID_PARAM5_X"
    return ""


@dataclass
class Mission:
    """The onboard mission (PX4 dataman): items, the current index, a change counter."""

    items: list[MissionItem] = field(default_factory=list)
    current: int = 0
    version: int = 0

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def valid(self) -> bool:
        """PX4's 'auto_mission_available': a non-empty, checked mission."""
        return bool(self.items) and any(i.command in NAV_COMMANDS for i in self.items)

    def replace(self, items: list[MissionItem]) -> None:
        self.items = list(items)
        self.current = 0
        self.version += 1


# --------------------------------------------------------------------------------------------
# legs
def _norm3(v) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


class Leg:
    """A straight leg from ``start`` to ``target`` (NED): a setpoint that moves along the line.

    :meth:`step` (dt) returns ``(position_sp, velocity_ff)``; the speed along the line rises and
    falls with the acceleration limit and never exceeds the horizontal cruise speed or the
    vertical limits (up / down) on the line's vertical share.
    """

    def __init__(self, start, target, cruise_xy: float, vel_up: float, vel_down: float,
                 acc_xy: float, acc_z: float, speed0: float = 0.0) -> None:
        self.start = tuple(float(c) for c in start)
        self.target = tuple(float(c) for c in target)
        d = tuple(b - a for a, b in zip(self.start, self.target))
        self.length = _norm3(d)
        self.dir = tuple(c / self.length for c in d) if self.length > 1e-6 else (0.0, 0.0, 0.0)
        horizontal = math.hypot(self.dir[0], self.dir[1])
        vertical = abs(self.dir[2])
        limits = [max(cruise_xy, 0.1) / horizontal if horizontal > 1e-6 else math.inf]
        if vertical > 1e-6:
            limits.append((vel_down if self.dir[2] > 0 else vel_up) / vertical)
        self.speed_max = max(min(limits), 0.1)
        accs = [acc_xy / horizontal if horizontal > 1e-6 else math.inf]
        if vertical > 1e-6:
            accs.append(acc_z / vertical)
        self.acc = max(min(accs), 0.1)
        self.s = 0.0
        self.speed = min(max(speed0, 0.0), self.speed_max)

    @property
    def done(self) -> bool:
        return self.s >= self.length - 1e-6

    def step(self, dt: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        remaining = self.length - self.s
        if remaining <= 1e-6:
            self.s, self.speed = self.length, 0.0
            return self.target, (0.0, 0.0, 0.0)
        brake = math.sqrt(2.0 * self.acc * remaining)
        self.speed = min(self.speed + self.acc * dt, self.speed_max, brake)
        self.s = min(self.s + self.speed * dt, self.length)
        p = tuple(a + self.s * c for a, c in zip(self.start, self.dir))
        v = tuple(self.speed * c for c in self.dir) if self.s < self.length else (0.0, 0.0, 0.0)
        return p, v  # type: ignore[return-value]


def land_speed(height_m: float, land_speed_mps: float, max_down_mps: float, alt1_m: float, alt2_m: float) -> float:
    """PX4's landing descent speed (FlightTaskAuto, MPC_LAND_ALT1/ALT2): MPC_Z_VEL_MAX_DN above ALT1,
    MPC_LAND_SPEED below ALT2, linear in between."""
    if not math.isfinite(height_m) or height_m <= alt2_m:
        return land_speed_mps
    if height_m >= alt1_m or alt1_m <= alt2_m:
        return max(max_down_mps, land_speed_mps)
    f = (height_m - alt2_m) / (alt1_m - alt2_m)
    return land_speed_mps + f * (max(max_down_mps, land_speed_mps) - land_speed_mps)


def rtl_return_altitude(current_rel_m: float, distance_m: float, return_alt_m: float, cone_deg: float,
                        acc_rad_m: float) -> float:
    """RTL's climb altitude above home (PX4 rtl_direct computeReturnAltitude): RTL_RETURN_ALT, lowered
    inside the cone of half-angle RTL_CONE_ANG above home, never below the current altitude."""
    target = return_alt_m
    if 0.0 < cone_deg < 90.0:
        if distance_m <= acc_rad_m:
            target = 2.0 * distance_m
        else:
            target = min(return_alt_m, max(2.0 * acc_rad_m, distance_m / math.tan(math.radians(cone_deg))))
    return max(current_rel_m, target)


__all__ = ["GlobalOrigin", "Mission", "MissionItem", "Leg", "SITL_HOME", "check_item", "land_speed",
           "rtl_return_altitude", "EARTH_RADIUS_M"]
