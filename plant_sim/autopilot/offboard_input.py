"""Offboard input of the simulated PX4's commander: the accepted setpoint types, offboard
availability (offboardCheck.cpp), the setpoint-source watch, the GCS heartbeat, and applying an
attitude/rate setpoint to the vehicle. Position/velocity setpoints are flown by the position loop
(position_loop.py).

Frames NED/FRD, SI units; thrust normalized 0..1 (it goes to the vehicle's mixer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_sim.autopilot.flight_modes import SEV_INFO, SEV_WARNING, FlightMode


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


class OffboardInput:
    """Offboard setpoints and the ground station's heartbeat.

    A mixin of :class:`plant_sim.autopilot.commander.Commander`: it works on the commander's state,
    which ``Commander.__init__`` sets up.
    """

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
