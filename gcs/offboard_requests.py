"""The offboard session's requests: what the pilot, a script or the dashboard asks of it.

``arm``, ``takeoff(alt_m)``, ``follow(path)``, ``hold``, ``land``, ``disarm``, ``kill`` and the
shutdown decision (Ctrl-C / SIGTERM: Hold in the air, PX4 LAND when low, disarm on the ground).
A request only chooses the next state (and sends the one command that state starts with); the
per-state handlers (:mod:`gcs.offboard_ground`, :mod:`gcs.offboard_flight`,
:mod:`gcs.offboard_failsafe`, :mod:`gcs.offboard_landing`) do the rest on the following ticks.
Frames/units: NED, metres, seconds (station clock); altitude = −z.
"""

from __future__ import annotations

import math

from gcs.link.commands import FORCE_DISARM_MAGIC, MAV_CMD_COMPONENT_ARM_DISARM
from gcs.offboard_types import (ARMED, ARMING, DISARMED, DISARMING, ENTERING_OFFBOARD, FAILED, HOLD, HOVER, IDLE,
                                KILLED, LANDED, LANDING, PREFLIGHT, PX4_LANDING, SEV_CRITICAL, SEV_ERROR, SEV_INFO,
                                SEV_WARNING, STREAMING, TAKEOFF, TELEMETRY_LOST)


class SessionRequests:
    """The session's public requests.

    A mixin of :class:`gcs.offboard.OffboardSession`: it works on the session's state, which
    ``OffboardSession.__init__`` sets up, and uses the session's helpers (``_enter``,
    ``_request_mode``, ...) and the reference builders of :class:`gcs.offboard_flight.FlightStates`
    and :class:`gcs.offboard_landing.Landing`.
    """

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

    def shutdown_request(self) -> str:
        """What shutdown should do now: "hold", "land", "disarm" or "nothing" (and starts it)."""
        now = self.link.clock()
        v = self.vehicle
        if not v.armed:
            self.output = "none"
            return "nothing"
        alt = self.altitude_m()
        if self.state in (PREFLIGHT, STREAMING, ARMING, ARMED, ENTERING_OFFBOARD, DISARMING) \
                and (alt or 0.0) < self.config.low_alt_m:
            self._enter(DISARMING, now, "shutdown: disarming on the ground")
            return "disarm"
        if alt is not None and alt < self.config.low_alt_m:
            self._enter(PX4_LANDING, now, "shutdown: low, landing (PX4 LAND)", SEV_WARNING)
            self._pending = self._request_mode("LAND")
            return "land"
        self._enter(HOLD, now, "shutdown: handing the vehicle to PX4 Hold", SEV_WARNING)
        self._pending = self._request_mode("HOLD")
        return "hold"
