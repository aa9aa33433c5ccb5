"""The offboard session: a small explicit state machine, non-blocking and clock-driven.

Flight sequence (``takeoff(alt_m)`` from the ground)::

    IDLE → PREFLIGHT → STREAMING (≥ stream_s of setpoints) → ARMING → ENTERING_OFFBOARD
         → TAKEOFF (minimum-jerk reference to the hover point) → HOVER
    HOVER → LANDING (GCS descent) or PX4_LANDING (AUTO.LAND) → DISARMING → LANDED

Other states: ARMED (armed on the ground, streaming idle), HOLD (the vehicle's own Hold,
GCS not streaming), TELEMETRY_LOST (controller frozen, last setpoint repeated; Hold is
commanded after ``hold_after_loss_s``), KILLED, DISARMED (disarmed while airborne), FAILED
(with :attr:`OffboardSession.failure`).

The session decides *what* the station streams each tick (:attr:`OffboardSession.output`:
"none", "idle" = level attitude + idle thrust, "control" = the position controller tracking
:attr:`OffboardSession.reference`, "last" = repeat the last setpoint) and sends the commands
(arm, mode changes, disarm) through the link's non-blocking command sender. Controller
freeze/reset are asked of the station through :class:`ControlHooks`.
Frames/units: NED, metres, seconds (station clock); altitude = −z.

This module is the state machine; its vocabulary (states, :class:`SessionConfig`,
:class:`Reference` (= ``ReferencePoint``), :class:`ControlHooks`) is :mod:`gcs.offboard_types`, the paths it flies
:mod:`gcs.trajectory`, the readiness checks and the EKF origin :mod:`gcs.preflight`. Their names stay
importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from gcs.link.commands import (FORCE_DISARM_MAGIC, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE,
                               CommandHandle, CommandResult)
from gcs.link.state import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, PX4_MODE_REQUEST
from gcs.offboard_types import (AIRBORNE_STATES, ARMED, ARMING, CONTROL_STATES, DISARMED, DISARMING,
                                ENTERING_OFFBOARD, FAILED, HOLD, HOVER, IDLE, KILLED, LANDED, LANDING, PREFLIGHT,
                                PX4_LANDING, SEV_CRITICAL, SEV_ERROR, SEV_INFO, SEV_NOTICE, SEV_WARNING, STREAMING,
                                TAKEOFF, TELEMETRY_LOST, ControlHooks, Reference, ReferencePoint, SessionConfig, Vec3)
from gcs.preflight import GlobalOrigin, preflight_problems
from gcs.trajectory import ConstantSpeedDescent, MinimumJerkSegment

_WATCH_DISARM_STATES = frozenset(AIRBORNE_STATES + (ARMED, DISARMING))  # a disarm here is a surprise
#: state → its OffboardSession._tick_* handler, filled once below the class (the state machine ticks
#: at 50 Hz: one dict lookup and a direct call, no lookup by name)
_TICK_METHOD: dict[str, Callable[[OffboardSession, float], None]] = {}


class OffboardSession:
    """The flight state machine; call :meth:`update` once per station tick (after the link poll)."""

    def __init__(self, link, hooks: ControlHooks, config: SessionConfig | None = None,
                 on_event: Callable[[int, str], None] | None = None) -> None:
        self.link = link
        self.hooks = hooks
        self.config = config or SessionConfig()
        self.on_event = on_event or (lambda severity, text: None)
        self.state = IDLE
        self.state_since = link.clock()
        self.failure: str | None = None
        self.output = "none"
        self.reference: Reference | None = None
        self.target_alt_m = 1.0
        self.hover_point: Vec3 | None = None
        self.ground_z: float | None = None
        self.flight_started_at: float | None = None
        self._goal = "none"          # "arm" or "fly": how far the ground sequence goes
        self._segment = None          # the path sampled for the reference (gcs.trajectory or follow())
        self._pending: CommandHandle | None = None
        self._attempts = 0
        self._retry_at = 0.0
        self._stream_since: float | None = None
        self._touchdown_since: float | None = None
        self._lost_since: float | None = None
        self._state_before_loss = HOVER
        self._mode_seen = False
        self._landing_requested = False
        self._yaw = 0.0
        self._origin = GlobalOrigin(self.config.global_origin)

    # ---- helpers ---------------------------------------------------------------------------
    @property
    def vehicle(self):
        return self.link.state

    @property
    def pending_command(self) -> CommandHandle | None:
        """The mode/arm command this session sent last and still tracks (None: none)."""
        return self._pending

    def _event(self, severity: int, text: str) -> None:
        self.on_event(severity, text)

    def _enter(self, state: str, now: float, text: str | None = None, severity: int = SEV_INFO) -> None:
        self.state = state
        self.state_since = now
        self._attempts = 0
        self._pending = None
        self._retry_at = now
        self._mode_seen = False
        if text:
            self._event(severity, text)

    def _fail(self, now: float, reason: str) -> None:
        self.failure = reason
        airborne = self.altitude_m() is not None and self.altitude_m() > self.config.low_alt_m
        self._enter(FAILED, now, f"session failed: {reason}", SEV_ERROR)
        if self.vehicle.armed and not airborne:
            self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        elif self.vehicle.armed:
            self._request_mode("HOLD")
        self.output = "none"

    def altitude_m(self) -> float | None:
        p = self.vehicle.position_ned
        if p is None:
            return None
        ground = self.ground_z if self.ground_z is not None else (
            self.vehicle.home_ned[2] if self.vehicle.home_ned is not None else 0.0)
        return ground - p[2]

    def _request_mode(self, name: str) -> CommandHandle:
        main, sub = PX4_MODE_REQUEST[name]
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self.vehicle.armed else 0)
        return self.link.command(MAV_CMD_DO_SET_MODE, float(base), float(main), float(sub))

    def _hold_reference_here(self) -> Reference:
        p = self.vehicle.position_ned or (0.0, 0.0, 0.0)
        return Reference(p, yaw=self.vehicle.yaw)

    def telemetry_fresh(self, now: float) -> bool:
        return self.vehicle.age("position", now) <= self.config.telemetry_timeout_s

    def preflight_problems(self, now: float) -> list[str]:
        """Reasons the vehicle is not ready for an offboard flight (empty = ready): see gcs.preflight."""
        return preflight_problems(self.vehicle, self.config, now)

    def _new_flight(self) -> None:
        self.ground_z = None
        self.hover_point = None
        self.reference = None
        self._segment = None

    # ---- requests (from the pilot, the script or the dashboard) ----------------------------
    def _ground_request_allowed(self, what: str, now: float) -> bool:
        """A ground request (arm, take-off) that arrives while DISARMING: if the vehicle already
        reports itself disarmed (a heartbeat decoded between two ticks), the disarm is complete and
        the session settles to LANDED first; while the vehicle is still armed it is refused with an
        event, never dropped silently."""
        if self.state != DISARMING:
            return True
        if not self.vehicle.armed and self.vehicle.has("heartbeat"):
            self.output = "none"
            self._enter(LANDED, now, "disarmed")
            return True
        self._event(SEV_WARNING, f"{what} refused: the vehicle is still disarming")
        return False

    def arm(self) -> None:
        """Arm on the ground (preflight and a setpoint stream first); stays ARMED streaming idle."""
        if not self._ground_request_allowed("arming", self.link.clock()):
            return
        if self.state in (IDLE, LANDED, FAILED, DISARMED) or (self.state == KILLED and not self.vehicle.armed):
            self._goal = "arm"
            self.failure = None
            self._new_flight()
            self._enter(PREFLIGHT, self.link.clock(), "arming requested")

    def takeoff(self, alt_m: float | None = None) -> None:
        """Fly to the hover point ``alt_m`` above the ground (or re-enter offboard from Hold)."""
        now = self.link.clock()
        if alt_m is not None:
            if not (math.isfinite(alt_m) and 0.2 <= alt_m <= 50.0):
                self._event(SEV_ERROR, f"take-off altitude {alt_m} m refused (0.2..50 m)")
                return
            self.target_alt_m = float(alt_m)
        if not self._ground_request_allowed("take-off", now):
            return
        self._goal = "fly"
        self._landing_requested = False
        if self.state in (IDLE, LANDED, FAILED, DISARMED) or (self.state == KILLED and not self.vehicle.armed):
            self.failure = None
            self._new_flight()
            self._enter(PREFLIGHT, now, f"take-off to {self.target_alt_m:.2f} m requested")
        elif self.state == ARMED:
            self._segment = None
            self._enter(ENTERING_OFFBOARD, now, "switching to OFFBOARD")
        elif self.state == HOLD and self.vehicle.armed:
            # back under GCS control from the vehicle's Hold: stream first, then OFFBOARD
            self.hooks.reset_controller(keep_output=False)
            self._segment = None
            self.reference = self._hold_reference_here()
            self._enter(ENTERING_OFFBOARD, now, "resuming offboard control from Hold")
        elif self.state in (HOVER, TAKEOFF, LANDING):  # re-target from the current reference, smoothly
            self._begin_climb(now)
            self._enter(TAKEOFF, now, f"moving to {self.target_alt_m:.2f} m")
            self._mode_seen = True

    def follow(self, path) -> None:
        """In HOVER, track ``path`` (anything with ``sample(t) -> (p, v, a)`` in NED m, m/s, m/s²)."""
        if self.state == HOVER:
            self._segment = path
            self._event(SEV_INFO, "following a reference path")

    def hold(self) -> None:
        """Hand the vehicle to PX4's Hold (AUTO.LOITER); the GCS stops streaming once accepted."""
        now = self.link.clock()
        if self.vehicle.armed and self.state not in (KILLED,):
            self._pending = None
            self._enter(HOLD, now, "Hold requested")
            self._pending = self._request_mode("HOLD")

    def land(self) -> None:
        """Land: GCS-controlled descent (``land_mode = "gcs"``) or PX4 AUTO.LAND."""
        now = self.link.clock()
        if self.state in (IDLE, LANDED, KILLED, DISARMED):
            return
        if self.state in (PREFLIGHT, STREAMING, ARMING, ARMED, ENTERING_OFFBOARD, FAILED) \
                and (self.altitude_m() or 0.0) < self.config.low_alt_m:
            self._enter(DISARMING, now, "on the ground: disarming")
            return
        if self.config.land_mode == "px4" or self.state in (HOLD, TELEMETRY_LOST):
            self._enter(PX4_LANDING, now, "landing (PX4 LAND)")
            self._pending = self._request_mode("LAND")
            return
        self._begin_descent(now)
        self._enter(LANDING, now, "landing (GCS descent)")

    def airborne(self) -> bool:
        """True when the vehicle is armed and off the ground (landed state or height above low_alt_m)."""
        alt = self.altitude_m()
        return self.vehicle.armed and (self.vehicle.landed_state in ("IN_AIR", "TAKEOFF", "LANDING")
                                       or (alt is not None and alt > self.config.low_alt_m))

    def disarm(self) -> None:
        """Disarm on the ground. Refused while airborne (land first, or :meth:`kill` to force)."""
        now = self.link.clock()
        if self.airborne():
            self._event(SEV_WARNING, "disarm refused: the vehicle is airborne (land first, or kill to force)")
            return
        if self.vehicle.armed or self.state not in (IDLE, LANDED):
            self._enter(DISARMING, now, "disarm requested")

    def kill(self) -> None:
        """Forced disarm (ARM_DISARM param2 21196): motors stop even in flight."""
        now = self.link.clock()
        handle = self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM_MAGIC)
        self.output = "none"
        self._enter(KILLED, now, "KILL: forced disarm sent", SEV_CRITICAL)
        self._pending = handle

    def _tick_killed(self, now: float) -> None:
        self.output = "none"
        h = self._pending
        if h is not None and h.done:
            if h.accepted:
                self.vehicle.armed = False
            else:  # never give up on a kill: resend until the vehicle confirms
                self._pending = self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM_MAGIC)

    # ---- references ------------------------------------------------------------------------
    def _begin_climb(self, now: float) -> None:
        """Minimum-jerk path from where we are (or the current reference) to the hover point."""
        p = self.vehicle.position_ned or (0.0, 0.0, 0.0)
        if self.ground_z is None:
            on_ground = self.state in (STREAMING, ARMING, ARMED, ENTERING_OFFBOARD, PREFLIGHT) and \
                not (self.vehicle.landed_state == "IN_AIR")
            self.ground_z = p[2] if on_ground else (self.vehicle.home_ned[2] if self.vehicle.home_ned else 0.0)
        hp = self.config.hover_point_ned
        x, y = (hp[0], hp[1]) if hp is not None else (p[0], p[1])
        if self.hover_point is not None and hp is None and self.state in CONTROL_STATES:
            x, y = self.hover_point[0], self.hover_point[1]
        self.hover_point = (x, y, self.ground_z - self.target_alt_m)
        start = self.reference.position_ned if (self.reference is not None and self.state in CONTROL_STATES) else p
        self._segment = MinimumJerkSegment.with_peak_speed(start, self.hover_point, now,
                                                           self.config.takeoff_speed_mps, self.config.min_takeoff_s)
        self._yaw = self.vehicle.yaw

    def _begin_descent(self, now: float) -> None:
        p = self.reference.position_ned if self.reference is not None else (self.vehicle.position_ned or (0, 0, 0))
        ground = self.ground_z if self.ground_z is not None else 0.0
        below = (p[0], p[1], ground + 0.3)  # aim 0.3 m below ground so contact happens at speed ≈ land speed
        distance = below[2] - p[2]
        self._segment = ConstantSpeedDescent(p, below, now, self.config.land_speed_mps) if distance > 0 else None
        self._touchdown_since = None

    def _reference_now(self, now: float) -> Reference:
        yaw = self._yaw
        if self._segment is None:
            p = self.hover_point or self._hold_reference_here().position_ned
            return Reference(p, yaw=yaw)
        pos, vel, acc = self._segment.sample(now)
        return Reference(pos, vel, acc, yaw)

    # ---- the tick --------------------------------------------------------------------------
    def update(self, now: float) -> None:
        """Advance the state machine one tick; sets :attr:`output` and :attr:`reference`."""
        v = self.vehicle
        # vehicle-side surprises first
        if self.state in _WATCH_DISARM_STATES and v.has("heartbeat") and not v.armed \
                and v.age("heartbeat", now) < 1.5 and now - self.state_since > 1.5:
            alt = self.altitude_m()
            if alt is not None and alt > self.config.low_alt_m:
                self.output = "none"
                self._enter(DISARMED, now, f"vehicle disarmed in the air ({alt:.2f} m)", SEV_CRITICAL)
            else:
                self.output = "none"
                self._enter(LANDED, now, "landed and disarmed")
            return
        if not self._origin.done and self.state != IDLE:
            self._origin.step(now, self.link, self._event)
        _TICK_METHOD[self.state](self, now)

    def _tick_idle(self, now: float) -> None:
        self.output = "none"

    _tick_landed = _tick_idle
    _tick_disarmed = _tick_idle

    def _tick_failed(self, now: float) -> None:
        self.output = "none"

    def _tick_preflight(self, now: float) -> None:
        self.output = "none"
        problems = self.preflight_problems(now)
        if not problems:
            self._event(SEV_INFO, "preflight checks passed")
            self._enter(STREAMING, now)
            self._stream_since = now
            self.reference = self._hold_reference_here()
            return
        if now - self.state_since > self.config.preflight_timeout_s:
            self._fail(now, "preflight: " + "; ".join(problems))

    def _tick_streaming(self, now: float) -> None:
        if self.airborne():  # a vehicle already flying (e.g. in Hold): never stream idle thrust to it
            if self.output != "control":
                self.hooks.reset_controller(keep_output=False)
                self.reference = self._hold_reference_here()
            self.output = "control"
        else:
            self.output = "idle"
        if now - (self._stream_since or now) >= self.config.stream_s:
            if self.vehicle.armed:
                self._enter(ARMED if self._goal == "arm" else ENTERING_OFFBOARD, now)
            else:
                self._enter(ARMING, now, "arming")

    def _tick_arming(self, now: float) -> None:
        self.output = "idle"
        if self._pending is not None and self._pending.accepted:
            self.vehicle.armed = True  # the ACK says so; the next heartbeat confirms (or corrects)
        if self.vehicle.armed:
            self.flight_started_at = now
            if self._goal == "fly":
                self._enter(ENTERING_OFFBOARD, now, "armed; switching to OFFBOARD")
            else:
                self._enter(ARMED, now, "armed")
            return
        self._drive_command(now, self.config.arm_attempts, "arming",
                            lambda: self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0))

    def _tick_armed(self, now: float) -> None:
        self.output = "idle"

    def _tick_entering_offboard(self, now: float) -> None:
        airborne = (self.altitude_m() or 0.0) > self.config.low_alt_m
        if self._segment is None:
            self._begin_climb(now)
        if airborne:  # resuming in the air: stream the controller holding the current point
            self.output = "control"
            if self.reference is None or self.state_since == now:
                self.reference = self._hold_reference_here()
        else:
            self.output = "idle"
        h = self._pending
        if self.vehicle.flight_mode == "OFFBOARD" or (h is not None and h.accepted):
            self.hooks.reset_controller(keep_output=airborne)
            self._begin_climb(now)
            self._enter(TAKEOFF, now, f"OFFBOARD; flying to {self.target_alt_m:.2f} m")
            self.output = "control"
            self.reference = self._reference_now(now)
            return
        self._drive_command(now, self.config.offboard_attempts, "OFFBOARD", lambda: self._request_mode("OFFBOARD"))

    def _drive_command(self, now: float, attempts: int, what: str, send: Callable[[], CommandHandle]) -> None:
        """Send a command, retry on rejection/timeout after ``retry_interval_s``, fail after ``attempts``."""
        h = self._pending
        if h is None:
            if now >= self._retry_at:
                self._attempts += 1
                self._pending = send()
            return
        if not h.done or h.accepted:
            return
        reason = h.result.value
        last_text = self.vehicle.statustexts[-1].text if self.vehicle.statustexts else ""
        if self._attempts >= attempts:
            self._fail(now, f"{what} {reason} after {self._attempts} attempts"
                       + (f" (vehicle says: {last_text})" if last_text else ""))
            return
        if h.result in (CommandResult.DENIED, CommandResult.UNSUPPORTED) and what == "arming":
            self._fail(now, f"{what} {reason}" + (f" (vehicle says: {last_text})" if last_text else ""))
            return
        self._event(SEV_NOTICE, f"{what} {reason}; retrying")
        self._pending = None
        self._retry_at = now + self.config.retry_interval_s

    def _check_offboard_kept(self, now: float) -> bool:
        """In control states: notice the vehicle leaving OFFBOARD (failsafe, pilot) and stop fighting it."""
        mode = self.vehicle.flight_mode
        if mode == "OFFBOARD":
            self._mode_seen = True
            return True
        if self._mode_seen or now - self.state_since > self.config.mode_confirm_timeout_s:
            self.output = "none"
            self._enter(HOLD, now, f"vehicle left OFFBOARD (now {mode}); GCS stopped streaming", SEV_WARNING)
            return False
        return True

    def _check_telemetry(self, now: float) -> bool:
        if self.telemetry_fresh(now):
            return True
        self._state_before_loss = self.state
        self._lost_since = now
        self.hooks.freeze_controller(True)
        self.output = "last"
        self._enter(TELEMETRY_LOST, now, "TELEMETRY LOST: controller frozen, repeating last setpoint", SEV_CRITICAL)
        return False

    def telemetry_fault(self, now: float, reason: str) -> None:
        """The station rejected a telemetry sample no vehicle can produce (gcs.plausibility).

        Flying on it is not an option: in the air the GCS stops streaming and hands the vehicle to
        PX4's Hold (its own estimator flies it); on the ground an arming sequence is abandoned
        (disarm). The failure is recorded, so a scripted flight reports it."""
        self.failure = f"telemetry fault: {reason}"
        if self.state in CONTROL_STATES + (TELEMETRY_LOST, ENTERING_OFFBOARD):
            if self.state == TELEMETRY_LOST:
                self.hooks.freeze_controller(False)
            self.output = "none"
            self._enter(HOLD, now, f"telemetry fault ({reason}): GCS stopped streaming, commanding Hold",
                        SEV_CRITICAL)
            self._pending = self._request_mode("HOLD")
            self.reference = None
        elif self.state in (PREFLIGHT, STREAMING, ARMING, ARMED):
            self._fail(now, self.failure)

    def _tick_takeoff(self, now: float) -> None:
        self.output = "control"
        if not self._check_telemetry(now) or not self._check_offboard_kept(now):
            return
        self.reference = self._reference_now(now)
        seg = self._segment
        p = self.vehicle.position_ned
        if seg is None or now < seg.t_end or p is None or self.hover_point is None:
            return
        error = math.dist(p, self.hover_point)
        if error < self.config.hover_tolerance_m:
            self._segment = None
            self._enter(HOVER, now, f"hovering at {self.target_alt_m:.2f} m")
            self._mode_seen = True
        elif now - seg.t_end > self.config.settle_timeout_s:  # keep the hover point, say it is not held
            self._segment = None
            self._enter(HOVER, now, f"hovering at {self.target_alt_m:.2f} m, but {error:.2f} m off the hover "
                        f"point after {self.config.settle_timeout_s:.0f} s", SEV_WARNING)
            self._mode_seen = True

    def _tick_hover(self, now: float) -> None:
        self.output = "control"
        if not self._check_telemetry(now) or not self._check_offboard_kept(now):
            return
        self.reference = self._reference_now(now)

    def _tick_landing(self, now: float) -> None:
        self.output = "control"
        if not self._check_telemetry(now) or not self._check_offboard_kept(now):
            return
        self.reference = self._reference_now(now)
        alt = self.altitude_m()
        vel = self.vehicle.velocity_ned
        low = alt is not None and alt < self.config.touchdown_alt_m and vel is not None \
            and abs(vel[2]) < self.config.touchdown_speed_mps
        if self.vehicle.landed_state == "ON_GROUND" and self.vehicle.age("landed", now) < 1.0 and alt is not None \
                and alt < 3 * self.config.touchdown_alt_m:
            low = True
        if low:
            self._touchdown_since = self._touchdown_since if self._touchdown_since is not None else now
            if now - self._touchdown_since >= self.config.touchdown_confirm_s:
                self._enter(DISARMING, now, "touchdown; disarming")
                self.output = "idle"
        else:
            self._touchdown_since = None

    def _tick_px4_landing(self, now: float) -> None:
        h = self._pending
        self.output = "none" if (h is not None and h.accepted) else ("last" if self.reference else "none")
        if h is not None and h.done and not h.accepted:
            if self._attempts < 5:
                self._pending = self._request_mode("LAND")
                self._attempts += 1
            else:
                self._event(SEV_ERROR, f"PX4 LAND {h.result.value}")
        # the vehicle disarms itself after touchdown (handled in update()); nothing else to do

    def _tick_hold(self, now: float) -> None:
        h = self._pending
        if h is not None and h.done and not h.accepted and self._attempts < 5:
            self._attempts += 1
            self._pending = self._request_mode("HOLD")
        # until PX4 confirms Hold, keep flying the vehicle (the controller keeps running on fresh
        # telemetry); then go silent: PX4 holds on its own. Without telemetry: silent at once.
        confirmed = h is None or h.accepted or self.vehicle.flight_mode == "HOLD"
        if confirmed or not self.telemetry_fresh(now) or now - self.state_since > 2.0 or self.reference is None:
            self.output = "none"
        else:
            self.output = "control"

    def _tick_telemetry_lost(self, now: float) -> None:
        if self.telemetry_fresh(now):
            self.hooks.freeze_controller(False)
            self.hooks.reset_controller(keep_output=True)  # bumpless: continue from the last output
            previous = self._state_before_loss
            self._enter(previous, now, f"telemetry back after {now - (self._lost_since or now):.2f} s; resuming",
                        SEV_NOTICE)
            self._mode_seen = True
            self.output = "control"
            self.reference = self._reference_now(now)
            return
        if now - (self._lost_since or now) >= self.config.hold_after_loss_s:
            self.hooks.freeze_controller(False)
            self.output = "none"
            self._enter(HOLD, now, "telemetry still lost: commanding Hold", SEV_CRITICAL)
            self._pending = self._request_mode("HOLD")
            return
        self.output = "last"

    def _tick_disarming(self, now: float) -> None:
        if self._pending is not None and self._pending.accepted:
            self.vehicle.armed = False  # the ACK says so; the next heartbeat confirms (or corrects)
        self.output = "idle" if self.vehicle.armed else "none"
        if not self.vehicle.armed and self.vehicle.has("heartbeat"):
            self.output = "none"
            self._enter(LANDED, now, "disarmed")
            return
        h = self._pending
        if h is None or (h.done and not h.accepted and self._attempts < 10 and now >= self._retry_at):
            self._attempts += 1
            self._pending = self.link.command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            self._retry_at = now + self.config.retry_interval_s
        elif h.done and not h.accepted and self._attempts >= 10:
            self._fail(now, f"disarm {h.result.value}")

    # ---- shutdown --------------------------------------------------------------------------
    def shutdown_request(self) -> str:
        """What shutdown should do now: "hold", "land", "disarm" or "nothing" (and starts it)."""
        now = self.link.clock()
        v = self.vehicle
        if not v.armed:
            self.output = "none"
            return "nothing"
        alt = self.altitude_m()
        if self.state in (PREFLIGHT, STREAMING, ARMING, ARMED, ENTERING_OFFBOARD, DISARMING) and (alt or 0.0) < self.config.low_alt_m:
            self._enter(DISARMING, now, "shutdown: disarming on the ground")
            return "disarm"
        if alt is not None and alt < self.config.low_alt_m:
            self._enter(PX4_LANDING, now, "shutdown: low, landing (PX4 LAND)", SEV_WARNING)
            self._pending = self._request_mode("LAND")
            return "land"
        self._enter(HOLD, now, "shutdown: handing the vehicle to PX4 Hold", SEV_WARNING)
        self._pending = self._request_mode("HOLD")
        return "hold"


_TICK_METHOD.update({state: getattr(OffboardSession, "_tick_" + state.lower()) for state in (
    IDLE, PREFLIGHT, STREAMING, ARMING, ARMED, ENTERING_OFFBOARD, TAKEOFF, HOVER, LANDING, PX4_LANDING, DISARMING,
    LANDED, HOLD, TELEMETRY_LOST, KILLED, DISARMED, FAILED)})

__all__ = ["OffboardSession", "SessionConfig", "Reference", "ReferencePoint", "MinimumJerkSegment", "ControlHooks",
           "CONTROL_STATES", "AIRBORNE_STATES", "ConstantSpeedDescent", "preflight_problems"]
