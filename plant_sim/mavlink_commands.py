"""The simulated PX4's command protocol: COMMAND_LONG/COMMAND_INT → COMMAND_ACK, SET_MODE
(PX4 commander and mavlink_receiver semantics).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from plant_sim.autopilot.commander import RESULT_ACCEPTED, RESULT_DENIED, RESULT_FAILED, RESULT_UNSUPPORTED, Outcome, SEV_INFO
from plant_sim.telemetry import MSG_AUTOPILOT_VERSION, MSG_STATUSTEXT, STREAMABLE, mavlink
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from plant_sim.mavlink_decode import DecodedFrame as Frame
    from plant_sim.mavlink_endpoint import Link

m = mavlink
isfinite = math.isfinite


def _finite(x: float) -> bool:
    return x == x and x not in (math.inf, -math.inf)

#: A sim-specific command (in MAVLink's user range 31000–31999): reply with the hostile-input
#: counters as STATUSTEXT lines and ACK ACCEPTED.
CMD_REPORT_COUNTERS = 31000

#: PX4 force-arm/disarm magic (param2 of MAV_CMD_COMPONENT_ARM_DISARM).
FORCE_MAGIC = 21196

_GLOBAL_COMMAND_FRAMES = frozenset({m.MAV_FRAME_GLOBAL, m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_INT,
                                    m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                                    m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


class CommandProtocol:
    """Handlers of :class:`plant_sim.mavlink_endpoint.MavlinkEndpoint` (a mixin: it uses the endpoint's
    commander, clock, links, counters and ``_targets_us``)."""

    def _ack(self, link: Link, frame: Frame, command: int, result: int, param2: int = 0) -> None:
        link.queue(m.MAVLINK_MSG_ID_COMMAND_ACK, command, result, 0, param2, frame.sysid, frame.compid)

    def _on_command_long(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return  # PX4 ignores commands for other systems/components
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        result = self._run_command(link, frame, msg.command, params)
        self._ack(link, frame, msg.command, result)

    def _on_command_int(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        x, y = float(msg.x), float(msg.y)
        if msg.frame in _GLOBAL_COMMAND_FRAMES:  # lat/lon in degE7 (INT32_MAX = not given)
            x = math.nan if msg.x == 0x7FFFFFFF else msg.x * 1e-7
            y = math.nan if msg.y == 0x7FFFFFFF else msg.y * 1e-7
        params = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        result = self._run_command(link, frame, msg.command, params, coord_frame=msg.frame)
        self._ack(link, frame, msg.command, result)

    def _amsl(self, alt: float, coord_frame: int) -> float:
        """A command's altitude as AMSL (COMMAND_INT relative frames are above home)."""
        if coord_frame in (m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) and isfinite(alt):
            home = self.commander.to_global(self.commander.home_ned)
            return alt + (home[2] if home is not None else 0.0)
        return alt

    def _home_amsl(self) -> float:
        home = self.commander.to_global(self.commander.home_ned)
        return home[2] if home is not None else math.nan

    def _run_command(self, link: Link, frame: Frame, command: int, p: Sequence[float],
                     coord_frame: int = m.MAV_FRAME_GLOBAL) -> int:
        cmd = self.commander
        if command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]) or p[0] not in (0.0, 1.0):
                return RESULT_DENIED
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            return self._outcome(cmd.handle_arm(p[0] == 1.0, force))
        if command == m.MAV_CMD_DO_SET_MODE:
            if not (_finite(p[0]) and _finite(p[1]) and _finite(p[2])):
                return RESULT_DENIED
            if not int(p[0]) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return RESULT_UNSUPPORTED  # PX4 only understands custom modes here
            return self._outcome(cmd.handle_set_mode(int(p[1]), int(p[2])))
        if command == m.MAV_CMD_NAV_TAKEOFF:
            return self._outcome(cmd.handle_takeoff(self._amsl(p[6], coord_frame), self._home_amsl()))
        if command == m.MAV_CMD_NAV_LAND:
            return self._outcome(cmd.handle_land())
        if command == m.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._outcome(cmd.handle_rtl())
        if command == m.MAV_CMD_DO_REPOSITION:
            speed = p[0] if isfinite(p[0]) and p[0] > 0 else math.nan
            return self._outcome(cmd.handle_reposition(p[4], p[5], self._amsl(p[6], coord_frame), p[3], speed))
        if command == m.MAV_CMD_MISSION_START:
            first = int(p[0]) if isfinite(p[0]) else 0
            return self._outcome(cmd.handle_mission_start(first))
        if command == m.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not isfinite(p[0]):
                return RESULT_DENIED
            return RESULT_ACCEPTED if cmd.set_mission_current(int(p[0])) else RESULT_DENIED
        if command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (_finite(p[0]) and _finite(p[1])):
                return RESULT_DENIED
            msgid = int(p[0])
            if msgid not in STREAMABLE:
                return RESULT_UNSUPPORTED
            link.schedule.set_interval_us(msgid, p[1], self.now)
            return RESULT_ACCEPTED
        if command == m.MAV_CMD_GET_MESSAGE_INTERVAL:
            if not _finite(p[0]):
                return RESULT_DENIED
            interval = link.schedule.interval_s(int(p[0]))
            link.queue(m.MAVLINK_MSG_ID_MESSAGE_INTERVAL, int(p[0]) & 0xFFFF,
                       -1 if interval is None else int(interval * 1e6))
            return RESULT_ACCEPTED
        if command == m.MAV_CMD_REQUEST_MESSAGE:
            if not _finite(p[0]):
                return RESULT_DENIED
            if self._send_one(link, int(p[0])):
                return RESULT_ACCEPTED
            return RESULT_FAILED if int(p[0]) in BUILDERS else RESULT_UNSUPPORTED  # known, no data yet
        if command == m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_one(link, MSG_AUTOPILOT_VERSION)
            return RESULT_ACCEPTED
        if command == CMD_REPORT_COUNTERS:
            for line in self.counter_lines():
                link.queue(MSG_STATUSTEXT, SEV_INFO, line[:50].encode(), 0, 0)
            return RESULT_ACCEPTED
        self.counters["unsupported_commands"] += 1
        return RESULT_UNSUPPORTED

    def _outcome(self, outcome: Outcome) -> int:
        return outcome.result

    def _on_set_mode(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system):
            return
        if msg.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            main = (msg.custom_mode >> 16) & 0xFF
            sub = (msg.custom_mode >> 24) & 0xFF
            self.commander.handle_set_mode(main, sub)



from plant_sim.mavlink_streams import BUILDERS  # noqa: E402  (REQUEST_MESSAGE knows the builders)
