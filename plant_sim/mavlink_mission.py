"""The simulated PX4's mission protocol (mavlink_mission.cpp: upload with MISSION_REQUEST_INT and
retries, download, clear, set current) and SET_GPS_GLOBAL_ORIGIN.
"""

from __future__ import annotations

import math

from plant_sim.autopilot.navigator import MissionItem, check_item
from plant_sim.autopilot.commander import SEV_WARNING
from plant_sim.telemetry import MSG_GPS_GLOBAL_ORIGIN, MSG_MISSION_CURRENT, mavlink
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from plant_sim.mavlink_decode import DecodedFrame as Frame
    from plant_sim.mavlink_endpoint import Link

m = mavlink
isfinite = math.isfinite


def _finite(x: float) -> bool:
    return x == x and x not in (math.inf, -math.inf)

#: mission transfer: PX4's retry timeout and count (mavlink_mission.cpp)
MISSION_RETRY_S = 0.25
MISSION_RETRIES = 10
MISSION_TYPE_MISSION = 0


class MissionProtocol:
    """Handlers of :class:`plant_sim.mavlink_endpoint.MavlinkEndpoint` (a mixin: it uses the endpoint's
    commander, clock, links, counters and ``_targets_us``)."""

    # ------------------------------------------------------------------ global origin
    def _on_set_gps_global_origin(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system):
            return
        self.commander.set_global_origin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    # ------------------------------------------------------------------ mission protocol (mavlink_mission.cpp)
    def _mission_ack(self, link: Link, frame: Frame, result: int, mission_type: int = MISSION_TYPE_MISSION) -> None:
        link.queue(m.MAVLINK_MSG_ID_MISSION_ACK, frame.sysid, frame.compid, result, mission_type)

    def _mission_request(self, rx: dict) -> None:
        rx["link"].queue(m.MAVLINK_MSG_ID_MISSION_REQUEST_INT, rx["sysid"], rx["compid"], rx["next"],
                         MISSION_TYPE_MISSION)
        rx["sent_at"] = self.now

    def _on_mission_count(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        if msg.mission_type != MISSION_TYPE_MISSION:
            self._mission_ack(link, frame, m.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.count == 0:
            self._mission_rx = None
            self.commander.mission.replace([])
            self.commander.mission_replaced()
            self._mission_ack(link, frame, m.MAV_MISSION_ACCEPTED)
            return
        if msg.count > 500:
            self._mission_ack(link, frame, m.MAV_MISSION_NO_SPACE)
            return
        self._mission_rx = {"link": link, "sysid": frame.sysid, "compid": frame.compid, "count": int(msg.count),
                            "items": [], "next": 0, "retries": 0, "sent_at": self.now}
        self._mission_request(self._mission_rx)

    def _on_mission_item(self, link: Link, frame: Frame) -> None:
        """Legacy float MISSION_ITEM: stored as MISSION_ITEM_INT (lat/lon × 1e7)."""
        msg = frame.msg
        global_frame = msg.frame in (0, 3, 10)
        scale = 1e7 if global_frame else 1e4
        self._store_mission_item(link, frame, msg, int(round(msg.x * scale)), int(round(msg.y * scale)))

    def _on_mission_item_int(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        self._store_mission_item(link, frame, msg, int(msg.x), int(msg.y))

    def _store_mission_item(self, link: Link, frame: Frame, msg, x: int, y: int) -> None:
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        rx = self._mission_rx
        if rx is None or (frame.sysid, frame.compid) != (rx["sysid"], rx["compid"]) or msg.mission_type != 0:
            return  # no upload in progress from this peer (PX4 ignores stray items)
        if msg.seq != rx["next"]:
            if msg.seq < rx["next"]:  # a repeat of one we have: the peer missed our request
                self._mission_request(rx)
            return
        item = MissionItem(int(msg.seq), int(msg.frame), int(msg.command), int(msg.current), int(msg.autocontinue),
                           float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), x, y,
                           float(msg.z), 0)
        problem = check_item(item)
        if problem:
            self._mission_rx = None
            self._mission_ack(link, frame, getattr(m, problem, m.MAV_MISSION_ERROR))
            self._statustext(SEV_WARNING, f"Mission rejected: item {msg.seq} {problem[12:].lower()}")
            return
        rx["items"].append(item)
        rx["next"] += 1
        rx["retries"] = 0
        if rx["next"] < rx["count"]:
            self._mission_request(rx)
            return
        self._mission_rx = None
        self.commander.mission.replace(rx["items"])
        self.commander.mission_replaced()
        self._mission_ack(link, frame, m.MAV_MISSION_ACCEPTED)

    def _on_mission_request_list(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        count = self.commander.mission.count if msg.mission_type == MISSION_TYPE_MISSION else 0
        link.queue(m.MAVLINK_MSG_ID_MISSION_COUNT, frame.sysid, frame.compid, count, msg.mission_type)

    def _on_mission_request_int(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        items = self.commander.mission.items
        if msg.mission_type != MISSION_TYPE_MISSION or not 0 <= msg.seq < len(items):
            self._mission_ack(link, frame, m.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        item = items[msg.seq]
        fields = item.fields(frame.sysid, frame.compid)
        current = 1 if msg.seq == self.commander.mission.current else 0
        fields = fields[:5] + (current,) + fields[6:]
        if frame.msgid == m.MAVLINK_MSG_ID_MISSION_REQUEST:  # legacy: float MISSION_ITEM
            scale = 1e-7 if item.frame in (0, 3, 5, 6, 10, 11) else 1e-4
            fields = fields[:11] + (item.x * scale, item.y * scale) + fields[13:]
            frame_no = {5: 0, 6: 3, 11: 10}.get(item.frame, item.frame)
            fields = fields[:3] + (frame_no,) + fields[4:]
            link.queue(m.MAVLINK_MSG_ID_MISSION_ITEM, *fields)
        else:
            link.queue(m.MAVLINK_MSG_ID_MISSION_ITEM_INT, *fields)

    def _on_mission_clear_all(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        if msg.mission_type in (MISSION_TYPE_MISSION, 255):  # 255: MAV_MISSION_TYPE_ALL
            self.commander.mission.replace([])
            self.commander.mission_replaced()
        self._mission_ack(link, frame, m.MAV_MISSION_ACCEPTED, msg.mission_type)

    def _on_mission_set_current(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        self.commander.set_mission_current(int(msg.seq))
        self._last_mission_current = self._mission_key = None  # announce at once

    def _on_mission_ack(self, link: Link, frame: Frame) -> None:
        pass  # the end of a download: nothing to release

    def _service_mission(self) -> None:
        """Re-request a missing item after MISSION_RETRY_S; give up after MISSION_RETRIES; send
        MISSION_ITEM_REACHED and MISSION_CURRENT (on change) on every link."""
        rx = self._mission_rx
        if rx is not None and self.now - rx["sent_at"] >= MISSION_RETRY_S:
            rx["retries"] += 1
            if rx["retries"] > MISSION_RETRIES:
                self._mission_rx = None
                rx["link"].queue(m.MAVLINK_MSG_ID_MISSION_ACK, rx["sysid"], rx["compid"],
                                 m.MAV_MISSION_OPERATION_CANCELLED, MISSION_TYPE_MISSION)
            else:
                self._mission_request(rx)
        cmd = self.commander
        key = (cmd.mission.version, cmd.mission.current, cmd.mission_finished, cmd.mode)
        if rx is None and not cmd.mission_reached and not cmd.origin_changed and key == self._mission_key:
            return  # nothing changed (the common case, every service point)
        self._mission_key = key
        if cmd.mission_reached:
            for seq in cmd.mission_reached:
                for link in self.links:
                    link.queue(m.MAVLINK_MSG_ID_MISSION_ITEM_REACHED, seq)
            cmd.mission_reached.clear()
        current = self._b_mission_current()
        if current != self._last_mission_current:
            self._last_mission_current = current
            for link in self.links:
                link.queue(MSG_MISSION_CURRENT, *current)
        if cmd.origin_changed:
            cmd.origin_changed = False
            fields = self._b_gps_global_origin()
            if fields is not None:
                for link in self.links:
                    link.queue(MSG_GPS_GLOBAL_ORIGIN, *fields)

