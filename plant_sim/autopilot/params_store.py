"""The simulated autopilot's parameters: PX4 names, PX4 defaults, typed and range-checked.

Only the parameters the sim actually uses are listed (the PARAM protocol serves exactly these).
Values are stored as Python floats; INT32 parameters hold integral values. Units are PX4's
(seconds, m/s, degrees for MPC_TILTMAX_AIR / _LND — the name is PX4's, the conversion happens where used).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

#: MAVLink MAV_PARAM_TYPE values used on the wire.
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: PX4 name (≤ 16 chars), default, type, allowed range, one-line meaning."""

    name: str
    default: float
    is_int: bool
    min: float
    max: float
    description: str

    @property
    def mav_type(self) -> int:
        return MAV_PARAM_TYPE_INT32 if self.is_int else MAV_PARAM_TYPE_REAL32


def _f(name: str, default: float, lo: float, hi: float, description: str) -> ParamSpec:
    return ParamSpec(name, float(default), False, float(lo), float(hi), description)


def _i(name: str, default: int, lo: int, hi: int, description: str) -> ParamSpec:
    return ParamSpec(name, float(default), True, float(lo), float(hi), description)


#: PX4 defaults (PX4-Autopilot main; see ../shared/reference/px4_mavlink.md).
PARAM_SPECS: tuple[ParamSpec, ...] = (
    # commander / failsafes
    _f("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "offboard loss timeout, s"),
    _i("COM_OBL_RC_ACT", 0, 0, 7, "offboard loss action: 0 pos hold,1 alt,2 stab,3 RTL,4 land,5 hold,6 term,7 disarm"),
    _f("COM_DISARM_LAND", 2.0, -1.0, 20.0, "auto-disarm delay after landing, s (<0 off)"),
    _f("COM_DISARM_PRFLT", 10.0, -1.0, 60.0, "auto-disarm if no takeoff after arming, s (<0 off)"),
    _f("COM_SPOOLUP_TIME", 1.0, 0.0, 30.0, "after arming, no take-off before the motors spooled up, s"),
    _f("COM_DL_LOSS_T", 10.0, 5.0, 300.0, "GCS data link loss timeout, s"),
    _i("NAV_DLL_ACT", 0, 0, 6, "data link loss action: 0 off, 1 hold, 2 RTL, 3 land, 5 terminate, 6 lockdown"),
    _f("BAT_CRIT_THR", 0.07, 0.05, 0.5, "critical battery fraction (arming refused below)"),
    _f("MIS_TAKEOFF_ALT", 2.5, 0.0, 80.0, "default takeoff altitude above home, m"),
    # navigator (AUTO modes, missions)
    _f("NAV_ACC_RAD", 2.0, 0.05, 200.0, "waypoint acceptance radius, m (PX4 default 10; sim 2: no look-ahead)"),
    _f("NAV_MC_ALT_RAD", 0.8, 0.05, 200.0, "multicopter waypoint altitude acceptance, m"),
    _f("RTL_RETURN_ALT", 60.0, 0.0, 150.0, "RTL return altitude above home, m"),
    _f("RTL_DESCEND_ALT", 30.0, 2.0, 100.0, "RTL loiter altitude above home before landing, m"),
    _f("RTL_LAND_DELAY", 0.0, -1.0, 300.0, "RTL hover time above home before landing, s (-1 forever)"),
    _i("RTL_CONE_ANG", 45, 0, 90, "RTL return altitude cone half-angle, deg (0 off)"),
    # position control (mc_pos_control)
    _f("MPC_THR_HOVER", 0.5, 0.1, 0.8, "hover thrust, normalized"),
    _i("MPC_USE_HTE", 1, 0, 1, "use the hover thrust estimator"),
    _f("MPC_XY_P", 0.95, 0.0, 2.0, "horizontal position P, 1/s"),
    _f("MPC_Z_P", 1.0, 0.0, 1.5, "vertical position P, 1/s"),
    _f("MPC_XY_VEL_P_ACC", 1.8, 1.2, 5.0, "horizontal velocity P, m/s^2 per m/s"),
    _f("MPC_XY_VEL_I_ACC", 0.4, 0.0, 60.0, "horizontal velocity I"),
    _f("MPC_XY_VEL_D_ACC", 0.2, 0.1, 2.0, "horizontal velocity D"),
    _f("MPC_Z_VEL_P_ACC", 4.0, 2.0, 15.0, "vertical velocity P"),
    _f("MPC_Z_VEL_I_ACC", 2.0, 0.2, 3.0, "vertical velocity I"),
    _f("MPC_Z_VEL_D_ACC", 0.0, 0.0, 2.0, "vertical velocity D"),
    _f("MPC_TILTMAX_AIR", 45.0, 20.0, 89.0, "maximum tilt in air, deg"),
    _f("MPC_TILTMAX_LND", 12.0, 10.0, 89.0, "maximum tilt during the take-off ramp (and landing), deg"),
    _f("MPC_THR_MIN", 0.12, 0.05, 1.0, "minimum collective thrust in air, normalized"),
    _f("MPC_THR_MAX", 1.0, 0.0, 1.0, "maximum collective thrust, normalized"),
    _f("MPC_XY_VEL_MAX", 12.0, 0.0, 20.0, "horizontal speed limit, m/s"),
    _f("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "ascent speed limit, m/s"),
    _f("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "descent speed limit, m/s"),
    _f("MPC_LAND_SPEED", 0.7, 0.6, 4.0, "landing descent speed, m/s"),
    _f("MPC_TKO_SPEED", 1.5, 1.0, 5.0, "takeoff climb speed, m/s"),
    _f("MPC_TKO_RAMP_T", 3.0, 0.0, 10.0, "take-off ramp: climb-speed limit from idle to full over this time, s"),
    _f("MPC_MANTHR_MIN", 0.08, 0.0, 1.0, "minimum throttle in manual modes (land detector threshold), normalized"),
    _f("MPC_XY_CRUISE", 5.0, 3.0, 20.0, "horizontal cruise speed in AUTO modes, m/s"),
    _f("MPC_ACC_HOR", 3.0, 2.0, 15.0, "horizontal acceleration in AUTO modes, m/s^2"),
    _f("MPC_ACC_UP_MAX", 4.0, 2.0, 15.0, "maximum upward acceleration in AUTO modes, m/s^2"),
    _f("MPC_ACC_DOWN_MAX", 3.0, 2.0, 15.0, "maximum downward acceleration in AUTO modes, m/s^2"),
    _f("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "below this height the landing descent slows down, m"),
    _f("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "below this height the vehicle descends at MPC_LAND_SPEED, m"),
    # attitude / rate control (mc_att_control, mc_rate_control) — applied by the vehicle if it can
    _f("MC_ROLL_P", 6.5, 0.0, 12.0, "roll attitude P, 1/s"),
    _f("MC_PITCH_P", 6.5, 0.0, 12.0, "pitch attitude P, 1/s"),
    _f("MC_YAW_P", 2.8, 0.0, 5.0, "yaw attitude P, 1/s"),
    _f("MC_YAW_WEIGHT", 0.4, 0.0, 1.0, "yaw weight in the attitude error"),
    _f("MC_ROLLRATE_P", 0.15, 0.01, 0.5, "roll rate P"),
    _f("MC_ROLLRATE_I", 0.2, 0.0, 10.0, "roll rate I"),
    _f("MC_ROLLRATE_D", 0.003, 0.0, 0.01, "roll rate D"),
    _f("MC_PITCHRATE_P", 0.15, 0.01, 0.6, "pitch rate P"),
    _f("MC_PITCHRATE_I", 0.2, 0.0, 10.0, "pitch rate I"),
    _f("MC_PITCHRATE_D", 0.003, 0.0, 0.01, "pitch rate D"),
    _f("MC_YAWRATE_P", 0.2, 0.0, 0.6, "yaw rate P"),
    _f("MC_YAWRATE_I", 0.1, 0.0, 10.0, "yaw rate I"),
    # identification
    _i("MAV_SYS_ID", 1, 1, 250, "this vehicle's MAVLink system id (read-only here)"),
    _i("MAV_TYPE", 2, 0, 40, "MAV_TYPE_QUADROTOR (read-only)"),
    _i("SYS_AUTOSTART", 10016, 0, 9999999, "airframe id (informational)"),
    _i("SYS_HITL", 0, -1, 2, "hardware in the loop (0: off; read-only here)"),
    # calibration ids: MAVSDK and QGC read them as "calibrated" (SITL's simulated sensor ids)
    _i("CAL_GYRO0_ID", 1310988, 0, 2147483647, "gyro 0 device id (calibrated when non-zero)"),
    _i("CAL_ACC0_ID", 1310988, 0, 2147483647, "accelerometer 0 device id (calibrated when non-zero)"),
    _i("CAL_MAG0_ID", 197388, 0, 2147483647, "magnetometer 0 device id (calibrated when non-zero)"),
)

READ_ONLY = frozenset({"MAV_SYS_ID", "MAV_TYPE", "SYS_AUTOSTART", "SYS_HITL", "CAL_GYRO0_ID", "CAL_ACC0_ID",
                       "CAL_MAG0_ID"})


class ParamError(ValueError):
    """A rejected parameter read or write (unknown name, wrong type, out of range)."""


class ParamStore:
    """Name → value with PX4 specs; ``set`` validates; listeners see accepted changes.

    The order of :attr:`names` is the PARAM protocol's index order.
    """

    def __init__(self, overrides: dict[str, float] | None = None,
                 specs: Iterable[ParamSpec] = PARAM_SPECS) -> None:
        self._specs = {s.name: s for s in specs}
        self.names: list[str] = list(self._specs)
        self._values = {name: spec.default for name, spec in self._specs.items()}
        self._listeners: list[Callable[[str, float], None]] = []
        self._validators: list[Callable[[str, float], str | None]] = []
        self.overridden = frozenset(overrides or {})
        for name, value in (overrides or {}).items():
            self.set(name, value, force=True)

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> float:
        try:   # one lookup (the commander reads several parameters at every service point)
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def get(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def get_int(self, name: str) -> int:
        try:
            return int(round(self._values[name]))
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def index_of(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def set(self, name: str, value: float, *, force: bool = False) -> float:
        """Validate and store; returns the stored value. Raises ParamError with the reason.

        ``force`` allows writing read-only parameters (used for start-up overrides).
        """
        spec = self.spec(name)
        if name in READ_ONLY and not force:
            raise ParamError(f"{name} is read-only")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{name}: not a number ({value!r})")
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f"{name}: must be finite (got {value})")
        if spec.is_int:
            if value != round(value):
                raise ParamError(f"{name}: must be an integer (got {value:g})")
            value = float(round(value))
        if not spec.min <= value <= spec.max:
            raise ParamError(f"{name}: {value:g} out of range {spec.min:g}..{spec.max:g}")
        for validator in list(self._validators):
            reason = validator(name, value)
            if reason:
                raise ParamError(f"{name}: {reason}")
        old = self._values[name]
        self._values[name] = value
        if value != old:
            for listener in list(self._listeners):
                listener(name, value)
        return value

    def add_validator(self, validator: Callable[[str, float], str | None]) -> None:
        """``validator(name, value)`` runs before a change is stored; a returned string refuses it
        (the reason). Used to apply MC_* gains to the vehicle, which may refuse them."""
        self._validators.append(validator)

    def adopt(self, values: dict[str, float], description: str = "onboard controller parameter") -> None:
        """Take current values from the vehicle (e.g. ``SimVehicle.px4_params()``): known names get
        the value (their range widened if needed), unknown ones are added as REAL32 parameters."""
        for name, value in values.items():
            value = float(value)
            if not math.isfinite(value) or len(name) > 16:
                continue
            spec = self._specs.get(name)
            if spec is None:
                spec = ParamSpec(name, value, False, min(0.0, value), max(1000.0, 10.0 * abs(value)), description)
                self._specs[name] = spec
                self.names.append(name)
            elif not spec.min <= value <= spec.max:
                spec = ParamSpec(name, spec.default, spec.is_int, min(spec.min, value), max(spec.max, value),
                                 spec.description)
                self._specs[name] = spec
            self._values[name] = value

    def on_change(self, listener: Callable[[str, float], None]) -> None:
        """Call ``listener(name, value)`` after every accepted change."""
        self._listeners.append(listener)

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)
