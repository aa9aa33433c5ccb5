"""The simulated PX4's commander: flight modes, arming and pre-arm checks, offboard entry and loss,
failsafes, takeoff / hold / land with the onboard position controller, landing detection and
auto-disarm.

It knows nothing about MAVLink bytes: the endpoint calls the ``handle_*`` / ``offboard_*`` methods
with decoded values and relays :meth:`drain_events` as STATUSTEXT. Time is the vehicle's simulated
time in seconds (``vehicle.t``); frames NED/FRD, SI units; thrust normalized 0..1 only where it goes
to the vehicle's mixer.

Mode semantics (PX4 with no RC):
- MANUAL: idle on the ground (motors at idle when armed); refused in the air.
- OFFBOARD: the latest offboard setpoint is flown — attitude/rate setpoints go straight to the
  vehicle's attitude controller, position/velocity setpoints through the onboard PX4 position
  cascade. Entry as PX4's commander has it (HealthAndArmingChecks/checks/offboardCheck.cpp): OFFBOARD
  is available while the latest offboard setpoint of any kind is younger than COM_OF_LOSS_T (one
  recent setpoint is enough), position/velocity kinds also needing a valid local position; loss
  after COM_OF_LOSS_T triggers COM_OBL_RC_ACT.
- AUTO.LOITER (Hold): hold the position where Hold was entered.
- AUTO.TAKEOFF: climb to MIS_TAKEOFF_ALT (or the commanded altitude) then Hold.
- AUTO.LAND: descend at MPC_LAND_SPEED, detect touchdown, disarm after COM_DISARM_LAND.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from plant_sim.autopilot.hover_thrust_estimator import HoverThrustEstimator, HoverThrustEstimatorParams
from plant_sim.autopilot.mc_pos_control import PositionControl, PositionControlParams, thrust_to_attitude
from plant_sim.autopilot.params_store import ParamStore
from plant_sim.telemetry import LocalEstimate, yaw_of

NAN = float("nan")
GRAVITY = 9.80665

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
    LAND = (4, 6)      # AUTO.LAND

    @property
    def custom_mode(self) -> int:
        """PX4 custom_mode packing: byte 2 = main mode, byte 3 = sub mode."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        return {"MANUAL": "Manual", "OFFBOARD": "Offboard", "HOLD": "Hold", "TAKEOFF": "Takeoff",
                "LAND": "Land"}[self.name]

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
        self.applied: tuple[int, tuple[float, float, float, float], tuple[float, float, float], float] = (
            0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)  # (type_mask, q, rates, thrust) last sent to the vehicle
        if hover_thrust is not None:
            self.params.set("MPC_THR_HOVER", min(max(hover_thrust, 0.1), 0.8))
        self.position_control = PositionControl(self._position_params())
        self.hover_estimator = HoverThrustEstimator(
            HoverThrustEstimatorParams(hover_thrust_init=self.params["MPC_THR_HOVER"]))
        self.position_control.set_hover_thrust(self.params["MPC_THR_HOVER"])
        px4_params = getattr(vehicle, "px4_params", None)
        if callable(px4_params):  # MC_* as the vehicle's attitude/rate controller really has them
            self.params.adopt(px4_params())
        self.params.add_validator(self._apply_vehicle_param)
        self.params.on_change(self._param_changed)
        self.counters = {"arm_refused": 0, "mode_refused": 0, "offboard_losses": 0, "pos_control_invalid": 0}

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

    def _param_changed(self, name: str, value: float) -> None:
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
        if self.mode is FlightMode.LAND:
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
        reason = ""
        if mode is FlightMode.OFFBOARD and not self.offboard_available(now):
            reason = "no recent offboard setpoint" if self._offboard_kind != "position" or \
                not now < self._last_offboard_t + self.params["COM_OF_LOSS_T"] else "no local position"
        elif mode is FlightMode.MANUAL and self.armed and not self.landed:
            reason = "manual control lost (no RC)"
        elif mode in (FlightMode.HOLD, FlightMode.LAND, FlightMode.TAKEOFF) and not self.estimate.valid(now):
            reason = "no local position"
        if reason:
            self.counters["mode_refused"] += 1
            self._event(SEV_CRITICAL, f"Switching to {mode.label} denied: {reason}")
            return Outcome(RESULT_TEMPORARILY_REJECTED, reason)
        self._enter_mode(mode, now)
        return Outcome(RESULT_ACCEPTED)

    def _enter_mode(self, mode: FlightMode, now: float, announce: bool = True) -> None:
        self.mode = mode
        self.failsafe = False if mode is FlightMode.OFFBOARD else self.failsafe
        if mode is FlightMode.HOLD:
            self._enter_hold(now)
        elif mode is FlightMode.TAKEOFF:
            self._takeoff_target_z = self.home_ned[2] - self.params["MIS_TAKEOFF_ALT"] if self.home_set else (
                self.estimate.position_ned[2] - self.params["MIS_TAKEOFF_ALT"])
            self._hold_target = self.estimate.position_ned
            self._hold_yaw = yaw_of(self.estimate.q_wxyz)
        elif mode is FlightMode.LAND:
            self._hold_target = self.estimate.position_ned
            self._hold_yaw = yaw_of(self.estimate.q_wxyz)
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
                      yaw_sp: float = NAN, yawspeed_sp: float = NAN) -> None:
        """One step of the onboard PX4 position cascade → attitude + thrust to the vehicle.

        Like PX4's takeoff logic, a landed vehicle stays at idle unless the setpoint asks it to
        climb (position ≥ 0.2 m above it, or an upward velocity / acceleration)."""
        est = self.estimate
        if self.landed and self.mode is not FlightMode.TAKEOFF and not self._wants_climb(
                position_sp, velocity_sp, acceleration_sp):
            self.position_control.reset_integrals()
            self._send_attitude(0, est.q_wxyz, None, 0.0, 0.0)
            return
        state_yaw = yaw_of(est.q_wxyz)
        acc = getattr(self.vehicle.state, "accel_ned", None)
        acceleration = (float(acc[0]), float(acc[1]), float(acc[2])) if acc is not None else None
        out = self.position_control.update(
            dt, est.position_ned, est.velocity_ned, acceleration_ned=acceleration,
            position_sp=position_sp, velocity_sp=velocity_sp, acceleration_sp=acceleration_sp,
            yaw_sp=yaw_sp, yawspeed_sp=yawspeed_sp, yaw=state_yaw)
        if not out.valid:
            self.counters["pos_control_invalid"] += 1
        if self.landed:
            # Still on the ground: lift off level. PX4 makes no horizontal corrections before take-off
            # and limits the tilt to MPC_TILTMAX_LND during its ramp (MulticopterPositionControl); the
            # sim's ground contact holds the attitude (a real frame pivots on its legs), so a tilt asked
            # on the ground only drives the rate loop into the mixer's limits, which then cut the
            # collective and keep the vehicle down.
            q, thrust = thrust_to_attitude((0.0, 0.0, out.thrust_ned[2]), out.yaw_sp)
        else:
            q, thrust = out.attitude()
        thrust = min(max(thrust, 0.0), 1.0)
        self._send_attitude(0, q, None, out.yawspeed_sp, thrust)
        # hover thrust estimator (PX4 fuses only while airborne)
        if self.params.get_int("MPC_USE_HTE") and not self.landed and acceleration is not None:
            self.hover_estimator.predict(dt)
            # PX4 fuses (−a_z, −thrust_sp_z): vertical acceleration and thrust, both positive up
            status = self.hover_estimator.fuse_accel_z(-acceleration[2], -out.thrust_ned[2])
            if status.valid:
                self.position_control.update_hover_thrust(status.hover_thrust)

    def _wants_climb(self, position_sp, velocity_sp, acceleration_sp) -> bool:
        z = self.estimate.position_ned[2]
        pz, vz, az = position_sp[2], velocity_sp[2], acceleration_sp[2]
        if pz == pz and pz < z - 0.2:
            return True
        if pz != pz and vz == vz and vz < -0.1:
            return True
        return pz != pz and vz != vz and az == az and az < -0.5

    # ------------------------------------------------------------------ the periodic step
    def next_step_time(self) -> float:
        """Simulated time of the next position-loop step (inf when no mode needs one)."""
        if not self.armed:
            return math.inf
        mode = self.mode
        if mode in (FlightMode.HOLD, FlightMode.LAND, FlightMode.TAKEOFF) or (
                mode is FlightMode.OFFBOARD and self._offboard_kind == "position"):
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
            return
        mode = self.mode
        needs_position = (mode in (FlightMode.HOLD, FlightMode.LAND, FlightMode.TAKEOFF)
                          or (mode is FlightMode.OFFBOARD and self._offboard_kind == "position"))
        if not needs_position or now < self._next_pos_t:
            return
        dt = self._pos_dt if self._next_pos_t == -math.inf else max(now - (self._next_pos_t - self._pos_dt), 1e-4)
        self._next_pos_t = now + self._pos_dt
        dt = min(dt, 0.1)
        if mode is FlightMode.HOLD:
            self._fly_position(now, dt, self._hold_target, (0.0, 0.0, 0.0), yaw_sp=self._hold_yaw)
        elif mode is FlightMode.TAKEOFF:
            self._step_takeoff(now, dt)
        elif mode is FlightMode.LAND:
            self._step_land(now, dt)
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
            self.mode = FlightMode.HOLD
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
        self._fly_position(now, dt, (tx, ty, NAN), (0.0, 0.0, self.params["MPC_LAND_SPEED"]),
                           yaw_sp=self._hold_yaw)

    # ------------------------------------------------------------------ detectors and failsafes
    def _update_land_detector(self, now: float) -> None:
        """Landed = ground contact with small speed (held 0.3 s); airborne = off the ground 0.1 s.

        The ground is the plane z = 0: while airborne and more than 0.3 m above it by the estimate,
        nothing can have changed and the (costly) true-state read is skipped."""
        if not self.landed and self.estimate.position_ned[2] < -0.3:
            self._landed_since = 0.0
            return
        state = self.vehicle.state
        on_ground = bool(getattr(state, "landed", False))
        vel = getattr(state, "velocity_ned", (0.0, 0.0, 0.0))
        slow = abs(float(vel[2])) < 0.5 and math.hypot(float(vel[0]), float(vel[1])) < 1.0
        if self.landed:
            if not on_ground:
                if self._airborne_since == -math.inf:
                    self._airborne_since = now
                if now - self._airborne_since >= 0.1:
                    self.landed = False
                    self._has_flown = True
            else:
                self._airborne_since = -math.inf
        else:
            if on_ground and slow:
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
        if self.mode is FlightMode.OFFBOARD and self.armed:
            if now - self.last_offboard_t > p["COM_OF_LOSS_T"]:
                self.counters["offboard_losses"] += 1
                self._failsafe(now, "offboard signal lost", self._offboard_loss_action())
        if p.get_int("NAV_DLL_ACT") != 0 and self.armed and not self.landed and not self._gcs_link_lost:
            if now - self._last_gcs_heartbeat > p["COM_DL_LOSS_T"] and self._last_gcs_heartbeat > -math.inf:
                self._gcs_link_lost = True
                action = {1: "hold", 2: "land", 3: "land", 5: "terminate", 6: "disarm"}.get(p.get_int("NAV_DLL_ACT"), "hold")
                self._failsafe(now, "no connection to GCS", action)

    def _offboard_loss_action(self) -> str:
        """COM_OBL_RC_ACT → action. Without RC: 0 position, 1 altitude, 2 stabilized, 5 hold → Hold;
        3 return → Land (the sim has no RTL), 4 land → Land; 6 terminate / 7 disarm → disarm."""
        return {3: "land", 4: "land", 6: "terminate", 7: "disarm"}.get(self.params.get_int("COM_OBL_RC_ACT"), "hold")

    def _failsafe(self, now: float, reason: str, action: str) -> None:
        self.failsafe = True
        self.failsafe_reason = reason
        label = {"hold": "Hold", "land": "Land", "terminate": "Terminate", "disarm": "Disarm"}[action]
        self._event(SEV_CRITICAL, f"Failsafe: {reason} - {label}")
        if action == "hold":
            self._enter_mode(FlightMode.HOLD, now, announce=False)
            self.failsafe = True
        elif action == "land":
            self._enter_mode(FlightMode.LAND, now, announce=False)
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
