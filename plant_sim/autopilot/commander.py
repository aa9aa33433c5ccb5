"""The simulated PX4's commander: flight modes, arming and pre-arm checks, offboard entry and loss,
failsafes, takeoff / hold / land with the onboard position controller, landing detection and
auto-disarm.

It knows nothing about MAVLink bytes: the endpoint calls the ``handle_*`` / ``offboard_*`` methods
with decoded values and relays :meth:`drain_events` as STATUSTEXT. Time is the vehicle's simulated
time in seconds (``vehicle.t``); frames NED/FRD, SI units; thrust normalized 0..1 only where it goes
to the vehicle's mixer.

Take-off in every position-controlled mode goes through PX4's take-off handling (takeoff.py,
mc_pos_control Takeoff.cpp): idle until spooled up and asked to climb, then a climb-speed ramp with
the tilt limited to MPC_TILTMAX_LND. The land detector uses PX4's thrust criteria
(MulticopterLandDetector.cpp) on the sim's ground contact.

Mode semantics (PX4 with no RC):
- MANUAL: idle on the ground (motors at idle when armed); refused in the air.
- OFFBOARD: the latest offboard setpoint is flown — attitude/rate setpoints go straight to the
  vehicle's attitude controller, position/velocity setpoints through the onboard PX4 position
  cascade. Entry as PX4's commander has it (HealthAndArmingChecks/checks/offboardCheck.cpp): OFFBOARD
  is available while the latest offboard setpoint of any kind is younger than COM_OF_LOSS_T (one
  recent setpoint is enough), position/velocity kinds also needing a valid local position; loss
  after COM_OF_LOSS_T triggers COM_OBL_RC_ACT.
- AUTO.LOITER (Hold): hold the position where Hold was entered, or fly to a DO_REPOSITION target.
- AUTO.TAKEOFF: climb to MIS_TAKEOFF_ALT (or the commanded altitude) then Hold.
- AUTO.LAND: descend (MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2),
  detect touchdown, disarm after COM_DISARM_LAND. Without a local position: Descend (level, open loop).
- AUTO.RTL: climb to the return altitude (RTL_RETURN_ALT inside the RTL_CONE_ANG cone), fly home,
  descend to RTL_DESCEND_ALT, wait RTL_LAND_DELAY, land at home.
- AUTO.MISSION: fly the uploaded mission (plant_sim.autopilot.navigator): waypoints, takeoff, land,
  loiter and RTL items; from the ground it takes off to the first item's altitude first.

Mode requirements are PX4's (commander ModeUtil/mode_requirements.cpp, multicopter): TAKEOFF needs a
local position, LAND a (relaxed) local position, Hold a global and local position, RTL global +
local position + home, Mission global + local position + a mission, OFFBOARD the offboard signal.
A refused switch answers TEMPORARILY_REJECTED with "Switching to <mode> is currently not possible"
and the failing check's text (modeCheck.cpp). Failsafe actions fall back in PX4's order
(failsafe/framework.cpp): Hold → Return → Land → Descend → Terminate. The global position exists
with GPS (PX4 SITL's home) or, on a mocap-only vehicle (``VehicleParams.gps`` false), once a ground
station sets the EKF origin with SET_GPS_GLOBAL_ORIGIN, as EKF2 with external vision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from px4lib.hover_thrust_estimator import HoverThrustEstimator, HoverThrustEstimatorParams
from px4lib.mc_pos_control import PositionControl, PositionControlParams
from plant_sim.autopilot.navigator import (
    CMD_DO_CHANGE_SPEED, CMD_LAND, CMD_LOITER_UNLIM, CMD_RETURN_TO_LAUNCH, CMD_TAKEOFF,
    FRAME_GLOBAL, FRAME_GLOBAL_INT, NAV_COMMANDS, SITL_HOME, GlobalOrigin, Leg, Mission, land_speed,
    rtl_return_altitude)
from plant_sim.autopilot.params_store import ParamStore
from plant_sim.autopilot.takeoff import SlewRate, TakeoffHandling, TakeoffState
from plant_sim.telemetry import LocalEstimate
from quadcommon.geometry import GRAVITY, yaw_of

NAN = float("nan")

# MAV_RESULT values (kept local so this module does not need pymavlink)
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4

# MAV_LANDED_STATE
LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4

# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6


class FlightMode(Enum):
    """PX4 modes the sim implements: value = (main mode, sub mode) of PX4's custom_mode."""

    MANUAL = (1, 0)
    OFFBOARD = (6, 0)
    HOLD = (4, 3)      # AUTO.LOITER
    TAKEOFF = (4, 2)   # AUTO.TAKEOFF
    LAND = (4, 6)      # AUTO.LAND (also PX4's Descend)
    MISSION = (4, 4)   # AUTO.MISSION
    RTL = (4, 5)       # AUTO.RTL

    @property
    def custom_mode(self) -> int:
        """PX4 custom_mode packing: byte 2 = main mode, byte 3 = sub mode."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        return {"MANUAL": "Manual", "OFFBOARD": "Offboard", "HOLD": "Hold", "TAKEOFF": "Takeoff",
                "LAND": "Land", "MISSION": "Mission", "RTL": "Return"}[self.name]

    @classmethod
    def from_px4(cls, main: int, sub: int) -> "FlightMode | None":
        """The mode for PX4 (main, sub); None if the sim does not implement it.

        AUTO with sub mode 0 means LOITER; POSCTL/ALTCTL (no RC here) are mapped to Hold.
        """
        if main == 4 and sub == 0:
            sub = 3
        if main in (2, 3):  # ALTCTL, POSCTL: hold position without sticks
            return cls.HOLD
        for mode in cls:
            if mode.value == (main, sub) or (mode is cls.MANUAL and main == 1):
                return mode
        return None


@dataclass
class OffboardAttitude:
    """An accepted SET_ATTITUDE_TARGET: attitude (or None for rates only), rates FRD rad/s or None,
    yaw-rate feed-forward rad/s, normalized thrust 0..1."""

    q_wxyz: tuple[float, float, float, float] | None
    body_rates_frd: tuple[float, float, float] | None
    yaw_rate_ff: float
    thrust: float


@dataclass
class OffboardPosition:
    """An accepted SET_POSITION_TARGET_LOCAL_NED in world NED (NaN = not given)."""

    position_ned: tuple[float, float, float]
    velocity_ned: tuple[float, float, float]
    acceleration_ned: tuple[float, float, float]
    yaw: float
    yaw_rate: float


@dataclass(frozen=True)
class Outcome:
    """Result of a command: MAV_RESULT and a human-readable reason (empty when accepted)."""

    result: int
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == RESULT_ACCEPTED


def _all_finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class Commander:
    """Modes, arming, offboard and failsafes of the simulated PX4 (see module docstring).

    ``vehicle`` is a :class:`plant_sim.vehicle.SimVehicle` (uses ``t``, ``state``, ``set_armed``,
    ``set_attitude_target``, ``set_rate_target``); ``estimate`` is the shared
    :class:`plant_sim.telemetry.LocalEstimate` (what LOCAL_POSITION_NED reports). Call
    :meth:`update` often (≥ 50 Hz of simulated time); the position loop runs at
    ``position_rate_hz``.
    """

    def __init__(self, vehicle, params: ParamStore | None = None, estimate: LocalEstimate | None = None,
                 *, position_rate_hz: float = 100.0, hover_thrust: float | None = None) -> None:
        self.vehicle = vehicle
        self.params = params if params is not None else ParamStore()
        self.estimate = estimate if estimate is not None else LocalEstimate()
        self.service_t: float | None = None  # set by SimRuntime around each service point
        self.mode = FlightMode.MANUAL
        self.armed = False
        self.failsafe = False
        self.failsafe_reason = ""
        self.landed = True
        self.ground_contact = False  # land detector: on the ground with low thrust (PX4 ground_contact)
        self._resting = True         # land detector: resting on the sim's ground plane (any thrust)
        self._events: list[tuple[int, str]] = []
        self._last_offboard_t = -math.inf   # when the latest offboard setpoint (any kind) arrived
        # who sends offboard setpoints: source -> last time heard (see note_setpoint_source)
        self._setpoint_sources: dict[tuple, float] = {}
        self._next_multi_source_warning = -math.inf
        self.multi_source_warnings = 0
        self._multi_source_count_warned = 0   # a new source warns at once, not after the period
        self.offboard_attitude: OffboardAttitude | None = None
        self.offboard_position: OffboardPosition | None = None
        self._offboard_kind = ""  # "attitude" | "position" — the latest accepted setpoint type
        self._last_gcs_heartbeat = -math.inf
        self._gcs_link_lost = False
        self._arm_time = -math.inf
        self._landed_since = 0.0
        self._airborne_since = -math.inf
        self._has_flown = False
        self._hold_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._hold_yaw = 0.0
        self._takeoff_target_z = -2.5
        self._pos_dt = 1.0 / position_rate_hz
        self._next_pos_t = -math.inf
        self._next_detector_t = -math.inf
        self.home_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.home_yaw = 0.0
        self.home_set = False
        # global position: GPS (PX4 SITL's home as the EKF origin) or, mocap only, none until a
        # ground station sets the origin (SET_GPS_GLOBAL_ORIGIN)
        self.has_gps = bool(getattr(getattr(vehicle, "params", None), "gps", True))
        self.origin: GlobalOrigin | None = GlobalOrigin(*SITL_HOME) if self.has_gps else None
        self.origin_changed = False        # the endpoint announces GPS_GLOBAL_ORIGIN when set
        self.mission = Mission()
        self.mission_reached: list[int] = []  # MISSION_ITEM_REACHED seqs to send
        self.mission_finished = False
        self._leg: Leg | None = None
        self._leg_takeoff = False          # the current leg is a take-off from the ground
        self._leg_yaw = NAN
        self._phase = ""                   # RTL / mission / hold sub-state
        self._phase_until = math.inf
        self._cruise = NAN                 # mission cruise speed (DO_CHANGE_SPEED), m/s
        self._rtl_alt_z = 0.0
        self._item_goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._descend_blind = False        # LAND without a local position (PX4 Descend)
        self.applied: tuple[int, tuple[float, float, float, float], tuple[float, float, float], float] = (
            0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)  # (type_mask, q, rates, thrust) last sent to the vehicle
        if hover_thrust is not None:
            self.params.set("MPC_THR_HOVER", min(max(hover_thrust, 0.1), 0.8))
        self.position_control = PositionControl(self._position_params())
        self.hover_estimator = HoverThrustEstimator(
            HoverThrustEstimatorParams(hover_thrust_init=self.params["MPC_THR_HOVER"]))
        self.position_control.set_hover_thrust(self.params["MPC_THR_HOVER"])
        # take-off handling and the tilt limit's slew (mc_pos_control MulticopterPositionControl.cpp)
        self.takeoff = TakeoffHandling()
        self._configure_takeoff()
        self._tilt_limit = SlewRate(0.2, math.radians(self.params["MPC_TILTMAX_LND"]))  # rad/s, rad
        px4_params = getattr(vehicle, "px4_params", None)
        if callable(px4_params):  # MC_* as the vehicle's attitude/rate controller really has them
            self.params.adopt(px4_params())
        self.params.add_validator(self._apply_vehicle_param)
        self.params.on_change(self._param_changed)
        self.counters = {"arm_refused": 0, "mode_refused": 0, "offboard_losses": 0, "pos_control_invalid": 0,
                         "mode_fallbacks": 0}

    # ------------------------------------------------------------------ parameters
    def _position_params(self, candidate: tuple[str, float] | None = None) -> PositionControlParams:
        values = self.params.as_dict()
        if candidate is not None:
            values[candidate[0]] = candidate[1]
        p = values
        return PositionControlParams(
            xy_p=p["MPC_XY_P"], z_p=p["MPC_Z_P"], xy_vel_p=p["MPC_XY_VEL_P_ACC"], xy_vel_i=p["MPC_XY_VEL_I_ACC"],
            xy_vel_d=p["MPC_XY_VEL_D_ACC"], z_vel_p=p["MPC_Z_VEL_P_ACC"], z_vel_i=p["MPC_Z_VEL_I_ACC"],
            z_vel_d=p["MPC_Z_VEL_D_ACC"], vel_max_xy=p["MPC_XY_VEL_MAX"], vel_max_up=p["MPC_Z_VEL_MAX_UP"],
            vel_max_down=p["MPC_Z_VEL_MAX_DN"], tilt_max_deg=p["MPC_TILTMAX_AIR"],
            thrust_min=min(p["MPC_THR_MIN"], p["MPC_THR_MAX"] - 0.01), thrust_max=p["MPC_THR_MAX"],
            hover_thrust=p["MPC_THR_HOVER"])

    def _configure_takeoff(self) -> None:
        p = self.params
        self.takeoff.configure(p["COM_SPOOLUP_TIME"], p["MPC_TKO_RAMP_T"], p["MPC_Z_VEL_P_ACC"])

    def _param_changed(self, name: str, value: float) -> None:
        if name in ("COM_SPOOLUP_TIME", "MPC_TKO_RAMP_T", "MPC_Z_VEL_P_ACC"):
            self._configure_takeoff()
        if name.startswith("MPC_"):
            try:
                self.position_control.set_params(self._position_params())
            except ValueError as exc:  # an inconsistent combination: keep the old one, say so
                self._event(SEV_WARNING, f"Param {name} not applied: {exc}")
            if name == "MPC_THR_HOVER":
                self.position_control.update_hover_thrust(value)
                self.hover_estimator.reset(value)

    def _apply_vehicle_param(self, name: str, value: float) -> str | None:
        """Check a parameter change before the store accepts it: MPC_* must give a consistent
        position controller; MC_* live in the vehicle's onboard attitude/rate controller and are
        applied there (the vehicle may refuse)."""
        if name.startswith("MPC_"):
            try:
                self._position_params((name, value))
            except ValueError as exc:
                return str(exc)
            return None
        if not name.startswith("MC_"):
            return None
        setter = getattr(self.vehicle, "set_param", None)
        if not callable(setter):
            return "the vehicle's controller has no such parameter"
        return None if setter(name, value) else "refused by the vehicle's attitude controller"

    # ------------------------------------------------------------------ events
    def _event(self, severity: int, text: str) -> None:
        self._events.append((severity, text[:50]))

    @property
    def has_events(self) -> bool:
        return bool(self._events)

    def drain_events(self) -> list[tuple[int, str]]:
        """STATUSTEXT events since the last call: (MAV_SEVERITY, text ≤ 50 chars)."""
        events, self._events = self._events, []
        return events

    # ------------------------------------------------------------------ derived status
    @property
    def now(self) -> float:
        """Simulated time, s: the runtime's instant while it services us, else ``vehicle.t``."""
        t = self.service_t
        return float(self.vehicle.t) if t is None else t

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.landed:
            return LANDED_ON_GROUND
        if self.mode is FlightMode.TAKEOFF:
            return LANDED_TAKEOFF
        if self.mode is FlightMode.LAND or (self.mode in (FlightMode.RTL, FlightMode.MISSION)
                                             and self._phase == "land"):
            return LANDED_LANDING
        return LANDED_IN_AIR

    @property
    def system_status(self) -> int:
        """MAV_STATE: 3 STANDBY disarmed, 4 ACTIVE armed, 5 CRITICAL in failsafe."""
        if self.failsafe and self.armed:
            return 5
        return 4 if self.armed else 3

    def offboard_available(self, now: float | None = None) -> bool:
        """PX4's offboard availability (offboardCheck.cpp): the latest offboard setpoint arrived less
        than COM_OF_LOSS_T ago, and a position/velocity setpoint also needs a valid local position."""
        now = self.now if now is None else now
        if not now < self._last_offboard_t + self.params["COM_OF_LOSS_T"]:
            return False
        return self._offboard_kind != "position" or self.estimate.valid(now)

    @property
    def last_offboard_t(self) -> float:
        return self._last_offboard_t

    # ------------------------------------------------------------------ global position, modes
    def global_position_valid(self, now: float | None = None) -> bool:
        """A global position estimate: the local one plus an EKF origin (GPS, or one set by a GCS)."""
        return self.origin is not None and self.estimate.valid(self.now if now is None else now)

    @property
    def home_global_valid(self) -> bool:
        """PX4's home_position.valid_hpos: home set where a global position existed."""
        return self.home_set and self.origin is not None

    def to_global(self, ned) -> tuple[float, float, float] | None:
        """Local NED → (lat°, lon°, alt m AMSL), or None without an origin."""
        return None if self.origin is None else self.origin.to_global(ned)

    def set_global_origin(self, lat_deg: float, lon_deg: float, alt_m: float) -> bool:
        """SET_GPS_GLOBAL_ORIGIN. EKF2 takes it only while no GPS fixes the origin; returns accepted."""
        if self.has_gps or not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and math.isfinite(alt_m)):
            return False
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return False
        self.origin = GlobalOrigin(float(lat_deg), float(lon_deg), float(alt_m))
        self.origin_changed = True
        self._event(SEV_INFO, "EKF global origin set")
        return True

    def mode_refusal(self, mode: "FlightMode", now: float | None = None) -> str:
        """Why ``mode`` cannot run now (PX4 mode_requirements.cpp + modeCheck.cpp texts); '' = it can."""
        now = self.now if now is None else now
        local = self.estimate.valid(now)
        if mode is FlightMode.OFFBOARD:
            if not now < self._last_offboard_t + self.params["COM_OF_LOSS_T"]:
                return "No offboard signal"
            if self._offboard_kind == "position" and not local:
                return "No valid local position estimate"
            return ""
        if mode in (FlightMode.TAKEOFF, FlightMode.LAND, FlightMode.HOLD, FlightMode.RTL, FlightMode.MISSION) \
                and not local:
            return "No valid local position estimate"
        if mode in (FlightMode.HOLD, FlightMode.RTL, FlightMode.MISSION) and not self.global_position_valid(now):
            return "No valid global position estimate"
        if mode is FlightMode.RTL and not self.home_global_valid:
            return "Home position not set"
        if mode is FlightMode.MISSION and not self.mission.valid:
            return "No mission available"
        return ""

    def prearm_failures(self, now: float | None = None) -> list[str]:
        """Reasons the vehicle may not arm right now (empty list: ready). Mode checks excluded."""
        now = self.now if now is None else now
        reasons = []
        if not self.estimate.valid(now):
            reasons.append("no local position estimate (mocap)")
        state = self.vehicle.state
        if not self.landed:
            reasons.append("vehicle not landed")
        v_ref = getattr(getattr(self.vehicle, "params", None), "v_ref_V", None)
        volts = float(getattr(state, "battery_voltage_V", NAN))
        if v_ref and math.isfinite(volts) and volts < 0.7 * v_ref:
            reasons.append("battery critically low")
        q = getattr(state, "q_wxyz", (1.0, 0.0, 0.0, 0.0))
        w, x, y, z = (float(c) for c in q)
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)
        if cos_tilt < math.cos(math.radians(30.0)):
            reasons.append("vehicle not level")
        return reasons

    @property
    def prearm_ok(self) -> bool:
        return not self.prearm_failures()

    # ------------------------------------------------------------------ arming
    def handle_arm(self, arm: bool, force: bool = False) -> Outcome:
        """ARM_DISARM. ``force`` (param2 = 21196) skips checks: forced disarm is the kill switch."""
        now = self.now
        if arm:
            if self.armed:
                return Outcome(RESULT_ACCEPTED)
            if not force:
                failures = self.prearm_failures(now)
                if self.mode is FlightMode.OFFBOARD and not self.offboard_available(now):
                    failures.append("no recent offboard setpoint")
                if self.mode in (FlightMode.RTL, FlightMode.LAND):  # PX4 mode_req_prevent_arming
                    failures.append("Mode not suitable for arming")
                elif self.mode is not FlightMode.MANUAL and not failures:
                    refusal = self.mode_refusal(self.mode, now)
                    if refusal:
                        failures.append(refusal)
                if failures:
                    self.counters["arm_refused"] += 1
                    self._event(SEV_CRITICAL, f"Arming denied: {failures[0]}")
                    return Outcome(RESULT_TEMPORARILY_REJECTED, failures[0])
            self._arm(now)
            return Outcome(RESULT_ACCEPTED)
        if not self.armed:
            return Outcome(RESULT_ACCEPTED)
        if not force and not self.landed:
            self.counters["arm_refused"] += 1
            self._event(SEV_CRITICAL, "Disarming denied: not landed")
            return Outcome(RESULT_TEMPORARILY_REJECTED, "not landed")
        self._disarm("kill switch" if force and not self.landed else "commanded")
        return Outcome(RESULT_ACCEPTED)

    def _arm(self, now: float) -> None:
        self.armed = True
        self._arm_time = now
        self._has_flown = False
        self.failsafe = False
        self.failsafe_reason = ""
        self.home_ned = self.estimate.position_ned
        self.home_yaw = yaw_of(self.estimate.q_wxyz)
        self.home_set = True
        self.position_control.reset_integrals()
        self.position_control.reset_derivative()
        self._tilt_limit.force(math.radians(self.params["MPC_TILTMAX_LND"]))
        self.vehicle.set_armed(True)
        self._apply_idle()
        if self.mode in (FlightMode.HOLD,):
            self._enter_hold(now)
        if self.mode is FlightMode.OFFBOARD:
            self._apply_offboard_attitude()
        self._event(SEV_INFO, "Armed by external command")

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.vehicle.set_armed(False)
        self.failsafe = False
        self._event(SEV_INFO, f"Disarmed ({why})")

    # ------------------------------------------------------------------ modes
    def handle_set_mode(self, main: int, sub: int) -> Outcome:
        """DO_SET_MODE / SET_MODE with PX4 custom main/sub mode."""
        mode = FlightMode.from_px4(int(main), int(sub))
        if mode is None:
            self.counters["mode_refused"] += 1
            self._event(SEV_WARNING, f"Mode {int(main)}/{int(sub)} not supported")
            return Outcome(RESULT_UNSUPPORTED, "mode not supported")
        return self.request_mode(mode)

    def request_mode(self, mode: FlightMode) -> Outcome:
        now = self.now
        if mode is self.mode:
            if mode is FlightMode.OFFBOARD:
                self.failsafe = False
            return Outcome(RESULT_ACCEPTED)
        reason = self.mode_refusal(mode, now)
        if not reason and mode is FlightMode.MANUAL and self.armed and not self.landed:
            reason = "No manual control input"
        if reason:
            self.counters["mode_refused"] += 1
            self._event(SEV_CRITICAL, f"Switching to {mode.label} is currently not possible")
            self._event(SEV_CRITICAL if mode is FlightMode.OFFBOARD else SEV_WARNING, reason)
            return Outcome(RESULT_TEMPORARILY_REJECTED, reason)
        self._enter_mode(mode, now)
        return Outcome(RESULT_ACCEPTED)

    def _enter_mode(self, mode: FlightMode, now: float, announce: bool = True) -> None:
        self.mode = mode
        self.failsafe = False if mode is FlightMode.OFFBOARD else self.failsafe
        self._leg = None
        self._phase = ""
        self._phase_until = math.inf
        self._descend_blind = False
        if mode is FlightMode.RTL:
            self._start_rtl(now)
        elif mode is FlightMode.MISSION:
            self._start_mission(now)
        elif mode is FlightMode.HOLD:
            self._enter_hold(now)
        elif mode is FlightMode.TAKEOFF:
            self._takeoff_target_z = self.home_ned[2] - self.params["MIS_TAKEOFF_ALT"] if self.home_set else (
                self.estimate.position_ned[2] - self.params["MIS_TAKEOFF_ALT"])
            self._hold_target = self.estimate.position_ned
            self._hold_yaw = yaw_of(self.estimate.q_wxyz)
        elif mode is FlightMode.LAND:
            self._hold_target = self.estimate.position_ned
            self._hold_yaw = yaw_of(self.estimate.q_wxyz)
            self._descend_blind = not self.estimate.valid(now)
        elif mode is FlightMode.OFFBOARD:
            self._apply_offboard_attitude()
        elif mode is FlightMode.MANUAL:
            self._apply_idle()
        self._next_pos_t = -math.inf
        if announce:
            self._event(SEV_INFO, f"Mode: {mode.label}")

    def _enter_hold(self, now: float) -> None:
        self._hold_target = self.estimate.position_ned
        self._hold_yaw = yaw_of(self.estimate.q_wxyz)

    def handle_takeoff(self, altitude_amsl_m: float, home_amsl_m: float) -> Outcome:
        """NAV_TAKEOFF: param7 is AMSL (NaN → MIS_TAKEOFF_ALT above home)."""
        now = self.now
        if not self.estimate.valid(now):
            return Outcome(RESULT_TEMPORARILY_REJECTED, "no local position")
        if not self.landed and self.mode is not FlightMode.TAKEOFF:
            return Outcome(RESULT_TEMPORARILY_REJECTED, "already flying")
        relative = self.params["MIS_TAKEOFF_ALT"]
        if math.isfinite(altitude_amsl_m) and altitude_amsl_m - home_amsl_m >= 0.5:
            relative = altitude_amsl_m - home_amsl_m
        outcome = self.request_mode(FlightMode.TAKEOFF)
        if outcome.accepted:
            base_z = self.home_ned[2] if self.home_set else self.estimate.position_ned[2]
            self._takeoff_target_z = base_z - relative
        return outcome

    def handle_land(self) -> Outcome:
        return self.request_mode(FlightMode.LAND)

    def handle_rtl(self) -> Outcome:
        return self.request_mode(FlightMode.RTL)

    def handle_reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float, yaw_deg: float = NAN,
                          speed_mps: float = NAN) -> Outcome:
        """MAV_CMD_DO_REPOSITION: Hold (AUTO.LOITER) and fly to the point (NaN fields: keep)."""
        now = self.now
        if self.landed or not self.armed:
            return Outcome(RESULT_TEMPORARILY_REJECTED, "vehicle landed")
        if self.mode is not FlightMode.HOLD:
            outcome = self.request_mode(FlightMode.HOLD)
            if not outcome.accepted:
                return outcome
        elif self.mode_refusal(FlightMode.HOLD, now):
            return Outcome(RESULT_TEMPORARILY_REJECTED, self.mode_refusal(FlightMode.HOLD, now))
        here = self.estimate.position_ned
        assert self.origin is not None
        north, east, down = here
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            north, east, _ = self.origin.to_local(lat_deg, lon_deg)
        if math.isfinite(alt_amsl_m):
            down = self.origin.alt_m - alt_amsl_m
        target = (north, east, down)
        yaw = math.radians(yaw_deg) if math.isfinite(yaw_deg) else NAN
        self._start_leg(target, speed_mps if math.isfinite(speed_mps) and speed_mps > 0 else NAN, yaw)
        self._hold_target = target
        if math.isfinite(yaw):
            self._hold_yaw = yaw
        return Outcome(RESULT_ACCEPTED)

    def handle_mission_start(self, first: int = 0) -> Outcome:
        """MAV_CMD_MISSION_START: start the mission at item ``first``."""
        if self.mission.valid and 0 <= first < self.mission.count:
            self.mission.current = first
        if self.mode is FlightMode.MISSION:
            self._start_mission(self.now)
            return Outcome(RESULT_ACCEPTED)
        return self.request_mode(FlightMode.MISSION)

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT; restarts the leg when flying the mission."""
        if not 0 <= seq < max(self.mission.count, 1) or not self.mission.items:
            return False
        self.mission.current = seq
        self.mission_finished = False
        if self.mode is FlightMode.MISSION:
            self._start_mission(self.now)
        return True

    def mission_replaced(self) -> None:
        """A new mission was uploaded (or cleared): PX4 restarts at item 0 (Hold if it was flying one)."""
        self.mission_finished = False
        self.mission_reached.clear()
        if self.mode is FlightMode.MISSION and not self.landed:
            if self.mission.valid:
                self._start_mission(self.now)
            elif not self.mode_refusal(FlightMode.HOLD):  # PX4: no mission left to fly → loiter
                self._enter_mode(FlightMode.HOLD, self.now)
            else:
                self._failsafe(self.now, "mission cleared", "hold")

    # ------------------------------------------------------------------ offboard input
    #: a source silent this long no longer counts as sending; warnings repeat at most this often
    SETPOINT_SOURCE_TIMEOUT_S = 2.0
    MULTI_SOURCE_WARNING_PERIOD_S = 5.0

    def note_setpoint_source(self, source: tuple) -> None:
        """The sender of the offboard setpoint about to be handed over: ``(link, sysid, compid,
        address or None)``. Setpoints from more than one source within
        :attr:`SETPOINT_SOURCE_TIMEOUT_S` are two controllers fighting over one vehicle (three
        ground stations flew one vehicle unnoticed): a STATUSTEXT warning, repeated every
        :attr:`MULTI_SOURCE_WARNING_PERIOD_S` while it lasts. The setpoints are still obeyed as PX4
        does (it has no notion of an owner); the warning is what the pilot gets."""
        now = self.now
        sources = self._setpoint_sources
        sources[source] = now
        if len(sources) < 2:
            return
        horizon = now - self.SETPOINT_SOURCE_TIMEOUT_S
        for key in [k for k, t in sources.items() if t < horizon]:
            del sources[key]
        n = len(sources)
        if n >= 2 and (now >= self._next_multi_source_warning or n > self._multi_source_count_warned):
            self._next_multi_source_warning = now + self.MULTI_SOURCE_WARNING_PERIOD_S
            self._multi_source_count_warned = n
            self.multi_source_warnings += 1
            ids = sorted({f"{k[1]}/{k[2]}" for k in sources})
            self._event(SEV_WARNING, f"Offboard setpoints from {n} sources: {','.join(ids)}")

    @property
    def setpoint_sources(self) -> list[tuple]:
        """The sources heard within :attr:`SETPOINT_SOURCE_TIMEOUT_S` (for tests and counters)."""
        horizon = self.now - self.SETPOINT_SOURCE_TIMEOUT_S
        return [k for k, t in self._setpoint_sources.items() if t >= horizon]

    def offboard_attitude_setpoint(self, sp: OffboardAttitude) -> None:
        """A validated attitude/rate setpoint (proof of life); applied now if in OFFBOARD."""
        self._last_offboard_t = self.now
        self.offboard_attitude = sp
        self._offboard_kind = "attitude"
        if self.mode is FlightMode.OFFBOARD and self.armed:
            self._apply_offboard_attitude()

    def offboard_position_setpoint(self, sp: OffboardPosition) -> None:
        """A validated position/velocity/acceleration setpoint (proof of life)."""
        self._last_offboard_t = self.now
        if self._offboard_kind != "position":
            self._next_pos_t = -math.inf
        self.offboard_position = sp
        self._offboard_kind = "position"

    def gcs_heartbeat(self) -> None:
        self._last_gcs_heartbeat = self.now
        if self._gcs_link_lost:
            self._gcs_link_lost = False
            self._event(SEV_INFO, "Data link regained")

    # ------------------------------------------------------------------ applying setpoints
    def _apply_idle(self) -> None:
        self._send_attitude(0, self.estimate.q_wxyz if self.estimate.samples else (1.0, 0.0, 0.0, 0.0), None, 0.0, 0.0)

    def _apply_offboard_attitude(self) -> None:
        sp = self.offboard_attitude
        if sp is None or self._offboard_kind != "attitude" or not self.armed:
            return
        if sp.q_wxyz is None:
            rates = sp.body_rates_frd or (0.0, 0.0, 0.0)
            self.vehicle.set_rate_target(rates, sp.thrust)
            self.applied = (128, (1.0, 0.0, 0.0, 0.0), rates, sp.thrust)
        else:
            self._send_attitude(0, sp.q_wxyz, sp.body_rates_frd, sp.yaw_rate_ff, sp.thrust)

    def _send_attitude(self, type_mask: int, q, rates, yaw_rate_ff: float, thrust: float) -> None:
        self.vehicle.set_attitude_target(q, thrust, body_rates_frd=rates, yaw_rate_ff=yaw_rate_ff)
        self.applied = (type_mask, tuple(q), tuple(rates) if rates is not None else (0.0, 0.0, yaw_rate_ff), thrust)

    def _fly_position(self, now: float, dt: float, position_sp, velocity_sp, acceleration_sp=(NAN, NAN, NAN),
                      yaw_sp: float = NAN, yawspeed_sp: float = NAN, want_takeoff: bool | None = None) -> None:
        """One step of the onboard PX4 position cascade → attitude + thrust to the vehicle.

        Take-off as mc_pos_control has it (MulticopterPositionControl.cpp + Takeoff.cpp): until
        the take-off state reaches RAMPUP (armed, spooled up, the setpoint asks to climb) the
        controller makes no corrections and idles; during RAMPUP the upward speed limit ramps from
        −g/MPC_Z_VEL_P_ACC (zero thrust) to MPC_Z_VEL_MAX_UP over MPC_TKO_RAMP_T and the tilt is
        limited to MPC_TILTMAX_LND; in FLIGHT the tilt limit slews to MPC_TILTMAX_AIR at 0.2 rad/s.
        Setpoints in NED (m, m/s, m/s²), yaw in rad; ``want_takeoff`` overrides the check of the setpoint
        (a navigator whose waypoint, not its first setpoint, asks to climb)."""
        est = self.estimate
        p = self.params
        if want_takeoff is None:
            want_takeoff = self._want_takeoff(now, position_sp, velocity_sp, acceleration_sp)
        state = self.takeoff.update_state(self.armed, self.landed, want_takeoff, now)
        not_taken_off = state < TakeoffState.RAMPUP
        flying = state >= TakeoffState.FLIGHT
        if not flying:  # MulticopterPositionControl.cpp: the hover thrust restarts from MPC_THR_HOVER
            self.position_control.set_hover_thrust(p["MPC_THR_HOVER"])
        if state is TakeoffState.RAMPUP and velocity_sp[2] == velocity_sp[2]:
            # the take-off ramp is not amended by an acceleration feed-forward
            acceleration_sp = (acceleration_sp[0], acceleration_sp[1], NAN)
        if not_taken_off or (flying and self.ground_contact):
            # not flying yet (or flying but on the ground): no corrections, a large downward acceleration
            # so the thrust is at its minimum, no integrator wind-up (MulticopterPositionControl.cpp)
            position_sp, velocity_sp, acceleration_sp = (NAN, NAN, NAN), (NAN, NAN, NAN), (0.0, 0.0, 100.0)
            yaw_sp = yawspeed_sp = NAN
            self.position_control.reset_integrals()
        tilt_deg = p["MPC_TILTMAX_LND"] if state < TakeoffState.FLIGHT else p["MPC_TILTMAX_AIR"]
        if self._resting:
            # Resting on the ground: the tilt limit restarts from level and, after lift-off, opens at the
            # limit's own 0.2 rad/s slew (as PX4's does from its initial value). The sim's ground contact
            # holds the frame level (a real one pivots on its legs), so a tilt asked on the ground keeps
            # the attitude error; at lift-off that step drives the rate loop into the mixer's limits,
            # whose desaturation then cuts the collective and drops the vehicle back (measured: 17.5°
            # asked at 1 cm with thrust 1.0 left all four motors at idle).
            self._tilt_limit.force(0.0)
            # and with the frame held level no horizontal correction can act: the horizontal integrator
            # would only wind up against the zero tilt limit (its tracking anti-windup)
            self.position_control.reset_integrals_xy()
        tilt = self._tilt_limit.update(math.radians(tilt_deg), dt)
        speed_up = self.takeoff.update_ramp(dt, p["MPC_Z_VEL_MAX_UP"])
        self.position_control.set_limits(tilt_max_rad=tilt, vel_max_up=min(speed_up, p["MPC_Z_VEL_MAX_UP"]),
                                         thrust_min=self.position_control.params.thrust_min if flying else 0.0)
        state_yaw = yaw_of(est.q_wxyz)
        acc = getattr(self.vehicle.state, "accel_ned", None)
        acceleration = (float(acc[0]), float(acc[1]), float(acc[2])) if acc is not None else None
        out = self.position_control.update(
            dt, est.position_ned, est.velocity_ned, acceleration_ned=acceleration,
            position_sp=position_sp, velocity_sp=velocity_sp, acceleration_sp=acceleration_sp,
            yaw_sp=yaw_sp, yawspeed_sp=yawspeed_sp, yaw=state_yaw)
        if not out.valid:
            self.counters["pos_control_invalid"] += 1
        q, thrust = out.attitude()
        thrust = min(max(thrust, 0.0), 1.0)
        self._send_attitude(0, q, None, out.yawspeed_sp, thrust)
        # hover thrust estimator (PX4 fuses only while airborne)
        if self.params.get_int("MPC_USE_HTE") and flying and not self.landed and acceleration is not None:
            self.hover_estimator.predict(dt)
            # PX4 fuses (−a_z, −thrust_sp_z): vertical acceleration and thrust, both positive up
            status = self.hover_estimator.fuse_accel_z(-acceleration[2], -out.thrust_ned[2])
            if status.valid:
                self.position_control.update_hover_thrust(status.hover_thrust)

    def _want_takeoff(self, now: float, position_sp, velocity_sp, acceleration_sp) -> bool:
        """Does the setpoint ask a landed vehicle to take off?

        OFFBOARD (MulticopterPositionControl.cpp): armed, a setpoint younger than 1 s, and a position
        setpoint above the vehicle, else an upward velocity, else an upward acceleration. Other modes
        (FlightTask.cpp _checkTakeoff): a position setpoint more than 0.2 m above, or a velocity
        setpoint faster than 0.3 m/s upwards. NED, m and m/s."""
        z = self.estimate.position_ned[2]
        pz, vz, az = position_sp[2], velocity_sp[2], acceleration_sp[2]
        if self.mode is FlightMode.OFFBOARD:
            if not (self.armed and now - self._last_offboard_t < 1.0):
                return False
            return (pz == pz and pz < z) or (vz == vz and vz < 0.0) or (az == az and az < 0.0)
        return (pz == pz and pz < z - 0.2) or (vz == vz and vz < -0.3)

    # ------------------------------------------------------------------ the periodic step
    def next_step_time(self) -> float:
        """Simulated time of the next position-loop step (inf when no mode needs one)."""
        if not self.armed:
            return math.inf
        mode = self.mode
        if mode in _POSITION_MODES or (mode is FlightMode.OFFBOARD and self._offboard_kind == "position"):
            return self._next_pos_t
        return math.inf

    def update(self, now: float | None = None) -> None:
        """Advance the commander to ``now`` (default ``vehicle.t``): land detection, failsafes,
        auto-disarm, and the position loop when a mode needs it."""
        now = self.now if now is None else now
        if not self.home_set and self.estimate.valid(now):  # home: where the estimate first is valid
            self.home_ned = self.estimate.position_ned
            self.home_yaw = yaw_of(self.estimate.q_wxyz)
            self.home_set = True
        if now >= self._next_detector_t:  # land detector + auto-disarm at 50 Hz (reads the true state)
            self._next_detector_t = now + 0.02
            self._update_land_detector(now)
            self._check_auto_disarm(now)
        self._check_failsafes(now)
        if not self.armed:
            if self.takeoff.state is not TakeoffState.DISARMED:
                self.takeoff.update_state(False, self.landed, False, now)
            return
        mode = self.mode
        needs_position = (mode in _POSITION_MODES
                          or (mode is FlightMode.OFFBOARD and self._offboard_kind == "position"))
        if not needs_position:
            if self.takeoff.state is not TakeoffState.FLIGHT:
                # no altitude control: the take-off handling is skipped (MulticopterPositionControl.cpp);
                # the sim also opens the tilt limit, so a later switch to a position mode in the air
                # does not start from the ground value
                self.takeoff.update_state(True, self.landed, False, now, skip_takeoff=True)
                self._tilt_limit.force(math.radians(self.params["MPC_TILTMAX_AIR"]))
            return
        if now < self._next_pos_t:
            return
        dt = self._pos_dt if self._next_pos_t == -math.inf else max(now - (self._next_pos_t - self._pos_dt), 1e-4)
        self._next_pos_t = now + self._pos_dt
        dt = min(dt, 0.1)
        if mode is FlightMode.HOLD:
            self._step_hold(now, dt)
        elif mode is FlightMode.TAKEOFF:
            self._step_takeoff(now, dt)
        elif mode is FlightMode.LAND:
            self._step_land(now, dt)
        elif mode is FlightMode.RTL:
            self._step_rtl(now, dt)
        elif mode is FlightMode.MISSION:
            self._step_mission(now, dt)
        else:
            sp = self.offboard_position
            self._fly_position(now, dt, sp.position_ned, sp.velocity_ned, sp.acceleration_ned, sp.yaw, sp.yaw_rate)

    def _step_takeoff(self, now: float, dt: float) -> None:
        tx, ty, _ = self._hold_target
        z = self.estimate.position_ned[2]
        target_z = self._takeoff_target_z
        climb = self.params["MPC_TKO_SPEED"]
        if z - target_z < 0.15 and not self.landed:
            self._hold_target = (tx, ty, target_z)
            self._takeoff_target_z = target_z
            if not self.mode_refusal(FlightMode.HOLD, now):  # PX4: Takeoff done → Hold, if Hold can run
                self.mode = FlightMode.HOLD
                self._leg = None
                self._event(SEV_INFO, "Takeoff complete: Hold")
            self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)
            return
        # climb at MPC_TKO_SPEED, blend into a position hold near the target altitude
        vz = -climb if z - target_z > climb / max(self.params["MPC_Z_P"], 1e-3) else NAN
        pz = NAN if vz == vz else target_z
        self._fly_position(now, dt, (tx, ty, pz), (0.0, 0.0, vz), yaw_sp=self._hold_yaw)

    def _step_land(self, now: float, dt: float) -> None:
        tx, ty, _ = self._hold_target
        if self.landed:
            self._send_attitude(0, self.estimate.q_wxyz, None, 0.0, 0.0)  # ground contact: thrust down
            return
        if self._descend_blind:  # PX4 Descend: level, a little below hover thrust, no position loop
            self._send_attitude(0, _level(yaw_of(self.estimate.q_wxyz)), None, 0.0,
                                0.85 * self.position_control.hover_thrust)
            return
        self._fly_position(now, dt, (tx, ty, NAN), (0.0, 0.0, self._land_speed()), yaw_sp=self._hold_yaw)

    def _land_speed(self) -> float:
        p = self.params
        ground_z = self.home_ned[2] if self.home_set else 0.0
        return land_speed(ground_z - self.estimate.position_ned[2], p["MPC_LAND_SPEED"], p["MPC_Z_VEL_MAX_DN"],
                          p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"])

    # ------------------------------------------------------------------ legs (Hold goto, RTL, mission)
    def _start_leg(self, target, speed_xy: float = NAN, yaw: float = NAN, takeoff: bool = False) -> None:
        """Start a straight leg to ``target`` (NED, m). A take-off leg climbs at MPC_TKO_SPEED with its
        acceleration limited to MPC_TKO_SPEED / MPC_TKO_RAMP_T, "to emulate the motor ramp" so the
        controller can track it (FlightTaskAuto.cpp _updateTrajConstraints), and waits for the take-off
        ramp to start before it moves."""
        p = self.params
        cruise = speed_xy if math.isfinite(speed_xy) and speed_xy > 0 else (
            self._cruise if math.isfinite(self._cruise) and self.mode is FlightMode.MISSION else p["MPC_XY_CRUISE"])
        here = self.estimate.position_ned
        vel_up, acc_z = p["MPC_Z_VEL_MAX_UP"], min(p["MPC_ACC_UP_MAX"], p["MPC_ACC_DOWN_MAX"])
        if takeoff:
            vel_up = min(p["MPC_TKO_SPEED"], vel_up)
            acc_z = min(acc_z, p["MPC_TKO_SPEED"] / max(p["MPC_TKO_RAMP_T"], 1e-3))
        self._leg_takeoff = takeoff
        self._leg = Leg(here, target, min(cruise, p["MPC_XY_VEL_MAX"]), vel_up, p["MPC_Z_VEL_MAX_DN"],
                        p["MPC_ACC_HOR"], acc_z)
        dx, dy = target[0] - here[0], target[1] - here[1]
        if math.isfinite(yaw):
            self._leg_yaw = yaw
        elif math.hypot(dx, dy) > 1.0:  # MIS_YAWMODE 0: heading towards the waypoint
            self._leg_yaw = math.atan2(dy, dx)
        else:
            self._leg_yaw = yaw_of(self.estimate.q_wxyz) if not math.isfinite(self._hold_yaw) else self._hold_yaw
        self._hold_yaw = self._leg_yaw

    def _fly_leg(self, now: float, dt: float) -> bool:
        """Fly the current leg one step; True once its setpoint is at the target and the vehicle
        within the acceptance radius (NAV_ACC_RAD horizontally, NAV_MC_ALT_RAD vertically)."""
        leg = self._leg
        if leg is None:
            return True
        if self._leg_takeoff and self.takeoff.state < TakeoffState.RAMPUP:
            # the take-off waypoint asks to climb (FlightTask.cpp _checkTakeoff); the leg's setpoint
            # starts moving with the motor ramp
            self._fly_position(now, dt, leg.start, (0.0, 0.0, 0.0), yaw_sp=self._leg_yaw,
                               want_takeoff=leg.target[2] < self.estimate.position_ned[2] - 0.2)
            return False
        position_sp, velocity_sp = leg.step(dt)
        self._fly_position(now, dt, position_sp, velocity_sp, yaw_sp=self._leg_yaw)
        if not leg.done:
            return False
        return self._near(leg.target)

    def _near(self, target, radius: float | None = None) -> bool:
        here = self.estimate.position_ned
        radius = self.params["NAV_ACC_RAD"] if radius is None else radius
        return (math.hypot(target[0] - here[0], target[1] - here[1]) <= radius
                and abs(target[2] - here[2]) <= self.params["NAV_MC_ALT_RAD"])

    def _step_hold(self, now: float, dt: float) -> None:
        if self._leg is not None:
            if self._fly_leg(now, dt):
                self._hold_target = self._leg.target
                self._leg = None
            return
        self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)

    # ------------------------------------------------------------------ RTL
    def _start_rtl(self, now: float, announce_phase: bool = True) -> None:
        """Climb to the return altitude, fly home, descend to RTL_DESCEND_ALT, wait, land at home."""
        p = self.params
        here = self.estimate.position_ned
        home = self.home_ned
        self._hold_yaw = yaw_of(self.estimate.q_wxyz)
        if self.landed:
            self._phase = "land"
            self._hold_target = here
            return
        distance = math.hypot(home[0] - here[0], home[1] - here[1])
        rel = home[2] - here[2]
        alt = rtl_return_altitude(rel, distance, p["RTL_RETURN_ALT"], float(p.get_int("RTL_CONE_ANG")), p["NAV_ACC_RAD"])
        self._rtl_alt_z = home[2] - alt
        if alt > rel + 0.5:
            self._phase = "climb"
            self._start_leg((here[0], here[1], self._rtl_alt_z), yaw=self._hold_yaw)
        else:
            self._begin_rtl_return()

    def _begin_rtl_return(self) -> None:
        home = self.home_ned
        self._phase = "return"
        self._start_leg((home[0], home[1], self._rtl_alt_z))

    def _step_rtl(self, now: float, dt: float) -> None:
        p = self.params
        home = self.home_ned
        phase = self._phase
        if phase == "climb":
            if self._fly_leg(now, dt):
                self._begin_rtl_return()
        elif phase == "return":
            if self._fly_leg(now, dt):
                descend_z = home[2] - p["RTL_DESCEND_ALT"]
                if self.estimate.position_ned[2] < descend_z - 0.5:
                    self._phase = "descend"
                    self._start_leg((home[0], home[1], descend_z), yaw=self._hold_yaw)
                else:
                    self._begin_rtl_wait(now, self._leg.target if self._leg else self.estimate.position_ned)
        elif phase == "descend":
            if self._fly_leg(now, dt):
                self._begin_rtl_wait(now, self._leg.target if self._leg else self.estimate.position_ned)
        elif phase == "wait":
            self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)
            if now >= self._phase_until:
                self._phase = "land"
                self._hold_target = (home[0], home[1], self._hold_target[2])
        else:  # land at home
            self._step_land(now, dt)

    def _begin_rtl_wait(self, now: float, where) -> None:
        delay = self.params["RTL_LAND_DELAY"]
        self._leg = None
        self._hold_target = tuple(where)
        self._phase = "wait"
        self._phase_until = math.inf if delay < 0 else now + delay

    # ------------------------------------------------------------------ mission
    def _item_target(self, item) -> tuple[float, float, float]:
        """A mission item's position in local NED (lat/lon 0 or NaN: here; NaN altitude: current)."""
        here = self.estimate.position_ned
        assert self.origin is not None
        north, east = here[0], here[1]
        if item.x != 0 or item.y != 0:
            north, east, _ = self.origin.to_local(item.lat_deg, item.lon_deg)
        down = here[2]
        if math.isfinite(item.z):
            if item.frame in (FRAME_GLOBAL, FRAME_GLOBAL_INT):
                down = self.origin.alt_m - item.z
            else:  # relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT*, MAV_FRAME_MISSION)
                down = self.home_ned[2] - item.z
        return north, east, down

    def _start_mission(self, now: float) -> None:
        self._leg = None
        self.mission_finished = False
        self._hold_target = self.estimate.position_ned
        self._hold_yaw = yaw_of(self.estimate.q_wxyz)
        self._begin_item(now)

    def _begin_item(self, now: float) -> None:
        """Set up the current item: skip (and apply) DO items, start a nav item's leg(s)."""
        mission = self.mission
        while mission.current < mission.count and mission.items[mission.current].command not in NAV_COMMANDS:
            item = mission.items[mission.current]
            if item.command == CMD_DO_CHANGE_SPEED and math.isfinite(item.param2) and item.param2 > 0:
                self._cruise = item.param2
            self._item_reached(mission.current)  # PX4 reports DO items as reached when passed
            mission.current += 1
        if mission.current >= mission.count:
            self._finish_mission()
            return
        item = mission.items[mission.current]
        if item.command == CMD_RETURN_TO_LAUNCH:  # PX4 ≥ 1.16: reached, mission complete, Return mode
            self._item_reached(mission.current)
            self.mission_finished = True
            self._enter_mode(FlightMode.RTL, now)
            return
        target = self._item_target(item)
        here = self.estimate.position_ned
        yaw = math.radians(item.param4) if item.command != CMD_LAND and math.isfinite(item.param4) else NAN
        if item.command == CMD_TAKEOFF:
            target = (here[0], here[1], min(target[2], here[2]))
            self._phase = "takeoff"
            self._start_leg(target, yaw=self._hold_yaw, takeoff=self.landed)
        elif self.landed:  # mission takeoff: climb to the item's altitude first (PX4 navigator)
            climb_z = min(target[2], self.home_ned[2] - self.params["MIS_TAKEOFF_ALT"])
            self._phase = "takeoff_then"
            self._start_leg((here[0], here[1], climb_z), yaw=self._hold_yaw, takeoff=True)
        elif item.command == CMD_LAND:
            self._phase = "to_land"
            self._start_leg((target[0], target[1], here[2]))
        else:
            self._phase = "leg"
            self._start_leg(target, yaw=yaw)
        self._item_goal = target

    def _item_reached(self, seq: int) -> None:
        self.mission_reached.append(seq)

    def _finish_mission(self) -> None:
        """Past the last item: PX4 loiters where it is (or stays landed) in Mission mode."""
        self.mission_finished = True
        self.mission.current = max(self.mission.count - 1, 0)
        self._phase = "done"
        self._leg = None
        self._hold_target = self.estimate.position_ned
        self._event(SEV_INFO, "Mission finished, loitering" if not self.landed else "Mission finished")

    def _next_item(self, now: float) -> None:
        self._item_reached(self.mission.current)
        self._advance(now)

    def _step_mission(self, now: float, dt: float) -> None:
        phase = self._phase
        mission = self.mission
        if phase == "done" or mission.current >= mission.count:
            if self.landed:
                self._send_attitude(0, self.estimate.q_wxyz, None, 0.0, 0.0)
            else:
                self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)
            return
        item = mission.items[mission.current]
        if phase == "takeoff_then":
            if self._fly_leg(now, dt):
                self._phase = "leg" if item.command != CMD_LAND else "to_land"
                goal = self._item_goal
                self._start_leg(goal if item.command != CMD_LAND else (goal[0], goal[1], self.estimate.position_ned[2]))
        elif phase in ("leg", "takeoff"):
            if self._fly_leg(now, dt):
                self._hold_target = self._leg.target if self._leg else self.estimate.position_ned
                self._leg = None
                hold = item.param1 if item.command != CMD_TAKEOFF and math.isfinite(item.param1) else 0.0
                if item.command == CMD_LOITER_UNLIM:
                    hold = math.inf
                self._item_reached(mission.current)  # PX4 reports arrival, then waits the hold time
                if hold > 0.0:
                    self._phase = "hold"
                    self._phase_until = now + hold
                else:
                    self._advance(now)
        elif phase == "hold":
            self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)
            if now >= self._phase_until:
                self._advance(now)
        elif phase == "to_land":
            if self._fly_leg(now, dt):
                self._hold_target = self._leg.target if self._leg else self.estimate.position_ned
                self._leg = None
                self._phase = "land"
        elif phase == "land":
            self._step_land(now, dt)
            if self.landed:
                self._next_item(now)

    def _advance(self, now: float) -> None:
        """Leave a reached item for the next one (or finish)."""
        self.mission.current += 1
        if self.mission.current >= self.mission.count:
            self._finish_mission()
        else:
            self._begin_item(now)

    # ------------------------------------------------------------------ detectors and failsafes
    def _check_mode_requirements(self, now: float) -> None:
        """PX4: a mode whose requirements are lost in flight falls back (Hold → Return → Land → Descend)."""
        mode = self.mode
        if not self.armed or self.landed or mode not in _POSITION_MODES or self._descend_blind:
            return
        reason = self.mode_refusal(mode, now)
        if mode is FlightMode.MISSION and reason == "No mission available":
            reason = ""  # an exhausted or replaced mission is handled by the navigator
        if reason:
            self.counters["mode_fallbacks"] += 1
            start = "land" if mode is FlightMode.LAND else "hold"
            self._failsafe(now, reason[:32], start)

    def _update_land_detector(self, now: float) -> None:
        """PX4's multicopter land detector on the sim's contact model (MulticopterLandDetector.cpp).

        Ground contact = resting on the ground plane z = 0, slow, *and* low thrust: the collective
        sent is at most MPC_THR_MIN + 30 % of (hover − MPC_THR_MIN). Landed additionally needs the
        minimum thrust (10 % of that range; MPC_MANTHR_MIN + 0.01 in modes without climb-rate
        control), held 0.3 s. So a vehicle the controller pushes up is never "landed", however
        slowly it leaves the ground. Landed ends at once when the thrust rises above the minimum
        (PX4's maybe-landed test fails) or when the vehicle has been off the ground for 0.1 s.
        Simplifications: the sim's contact and true speed stand in for the estimate's "no movement"
        tests, one 0.3 s stage stands for PX4's three LNDMC_TRIG_TIME / 3 stages, and PX4's
        "commanded descent" condition on ground contact in climb-rate modes is not modelled.

        While airborne and more than 0.3 m above the ground by the estimate, nothing can have
        changed and the (costly) true-state read is skipped."""
        if not self.landed and self.estimate.position_ned[2] < -0.3:
            self._landed_since = 0.0
            self.ground_contact = self._resting = False
            return
        if not self.armed:  # PX4: disarmed counts as ground contact
            self.ground_contact = True
        state = self.vehicle.state
        on_ground = bool(getattr(state, "landed", False))
        self._resting = on_ground
        vel = getattr(state, "velocity_ned", (0.0, 0.0, 0.0))
        slow = abs(float(vel[2])) < 0.5 and math.hypot(float(vel[0]), float(vel[1])) < 1.0
        thrust = float(self.applied[3])
        p = self.params
        thr_min = p["MPC_THR_MIN"]
        hover = self.position_control.hover_thrust
        climb_rate_control = (self.mode in _POSITION_MODES
                              or (self.mode is FlightMode.OFFBOARD and self._offboard_kind == "position"))
        low_thrust = thrust <= thr_min + (hover - thr_min) * 0.3
        min_thrust = thrust <= (thr_min + (hover - thr_min) * 0.1 if climb_rate_control
                                else p["MPC_MANTHR_MIN"] + 0.01)
        if self.armed:
            self.ground_contact = on_ground and slow and low_thrust
        else:  # disarmed (a kill in the air): no thrust criterion, resting on the ground is enough
            min_thrust = True
        if self.landed:
            if not self.armed:
                self._airborne_since = -math.inf
                return
            if not min_thrust:
                self.landed = False
                self._has_flown = True
                self._airborne_since = -math.inf
            elif not on_ground:
                if self._airborne_since == -math.inf:
                    self._airborne_since = now
                if now - self._airborne_since >= 0.1:
                    self.landed = False
                    self._has_flown = True
            else:
                self._airborne_since = -math.inf
        else:
            if on_ground and slow and min_thrust:
                if self._landed_since <= 0.0:
                    self._landed_since = now if now > 0.0 else 1e-9
                if now - self._landed_since >= 0.3:
                    self.landed = True
                    self._airborne_since = -math.inf
                    self._event(SEV_INFO, "Landing detected")
            else:
                self._landed_since = 0.0

    def _check_failsafes(self, now: float) -> None:
        p = self.params
        self._check_mode_requirements(now)
        if self.mode is FlightMode.OFFBOARD and self.armed:
            if now - self.last_offboard_t > p["COM_OF_LOSS_T"]:
                self.counters["offboard_losses"] += 1
                self._failsafe(now, "offboard signal lost", self._offboard_loss_action())
        if p.get_int("NAV_DLL_ACT") != 0 and self.armed and not self.landed and not self._gcs_link_lost:
            if now - self._last_gcs_heartbeat > p["COM_DL_LOSS_T"] and self._last_gcs_heartbeat > -math.inf:
                self._gcs_link_lost = True
                action = {1: "hold", 2: "rtl", 3: "land", 5: "terminate", 6: "disarm"}.get(p.get_int("NAV_DLL_ACT"), "hold")
                self._failsafe(now, "no connection to GCS", action)

    def _offboard_loss_action(self) -> str:
        """COM_OBL_RC_ACT → action. Without RC: 0 position, 1 altitude, 2 stabilized, 5 hold → Hold;
        3 Return, 4 Land; 6 terminate / 7 disarm → disarm. Unavailable modes fall back (_failsafe)."""
        return {3: "rtl", 4: "land", 6: "terminate", 7: "disarm"}.get(self.params.get_int("COM_OBL_RC_ACT"), "hold")

    def fallback_action(self, action: str, now: float | None = None) -> str:
        """PX4's failsafe fallback (failsafe/framework.cpp): the first of Hold → Return → Land →
        Descend → Terminate, from ``action`` on, whose mode can run now."""
        now = self.now if now is None else now
        if action in ("terminate", "disarm"):
            return action
        chain = ("hold", "rtl", "land", "descend")
        modes = {"hold": FlightMode.HOLD, "rtl": FlightMode.RTL, "land": FlightMode.LAND}
        for candidate in chain[chain.index(action):]:
            if candidate == "descend" or not self.mode_refusal(modes[candidate], now):
                return candidate
        return "terminate"

    def _failsafe(self, now: float, reason: str, action: str) -> None:
        action = self.fallback_action(action, now)
        self.failsafe = True
        self.failsafe_reason = reason
        label = {"hold": "Hold", "rtl": "Return", "land": "Land", "descend": "Descend", "terminate": "Terminate",
                 "disarm": "Disarm"}[action]
        self._event(SEV_CRITICAL, f"Failsafe: {reason} - {label}")
        if action in ("hold", "rtl", "land", "descend"):
            mode = {"hold": FlightMode.HOLD, "rtl": FlightMode.RTL}.get(action, FlightMode.LAND)
            self._enter_mode(mode, now, announce=False)
            if action == "descend":
                self._descend_blind = True
            self.failsafe = True
        else:
            self._enter_mode(FlightMode.HOLD, now, announce=False)
            self._disarm(reason)

    def _check_auto_disarm(self, now: float) -> None:
        if not self.armed or not self.landed:
            return
        p = self.params
        if self._has_flown:
            delay = p["COM_DISARM_LAND"]
            since = self._landed_since if self._landed_since > 0.0 else now
            if delay >= 0.0 and now - since >= max(delay, 0.0) + 0.3:
                self._disarm("landed")
        else:
            delay = p["COM_DISARM_PRFLT"]
            if delay > 0.0 and now - self._arm_time >= delay:
                self._disarm("no takeoff")


#: modes flown by the onboard position controller (and the navigator)
# a tuple, not a set: membership is tested several times per service point, and a set would hash the
# member through Enum.__hash__ (a Python-level call) each time; a tuple compares identities in C
_POSITION_MODES = (FlightMode.HOLD, FlightMode.LAND, FlightMode.TAKEOFF, FlightMode.RTL, FlightMode.MISSION)


def _level(yaw: float) -> tuple[float, float, float, float]:
    """Level attitude with heading ``yaw`` (w, x, y, z)."""
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))
