"""The simulated PX4's global position, mode requirements, failsafe fallbacks, AUTO modes and the
mission protocol — in process on the simulated clock, through real MAVLink bytes decoded by pymavlink
(an independent client). PX4 behaviour per commander ModeUtil/mode_requirements.cpp,
HealthAndArmingChecks/checks/modeCheck.cpp, failsafe/framework.cpp, navigator, mavlink_mission.cpp."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as m

from tests.test_sim_mavlink import HOLD, LAND, OFFBOARD, SimRig

HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's home
RTL = (4 << 16) | (5 << 24)
MISSION = (4 << 16) | (4 << 24)


def _stream_everything(rig: SimRig) -> None:
    for msgid in (m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, m.MAVLINK_MSG_ID_GPS_RAW_INT, m.MAVLINK_MSG_ID_HOME_POSITION,
                  m.MAVLINK_MSG_ID_SYS_STATUS, m.MAVLINK_MSG_ID_MISSION_CURRENT):
        assert rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 2e5).result == 0


def _texts(rig: SimRig, since: int = 0) -> list[str]:
    return [msg.text for _, msg in rig.log[since:] if msg.get_type() == "STATUSTEXT"]


def _mode(rig: SimRig) -> int:
    return rig.latest("HEARTBEAT").custom_mode


def _run_until(rig: SimRig, pred, timeout: float) -> bool:
    end = rig.t + timeout
    while rig.t < end:
        rig.tick()
        if pred():
            return True
    return False


def _takeoff(rig: SimRig) -> None:
    assert rig.command(400, 1).result == 0
    assert rig.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan).result == 0
    assert _run_until(rig, lambda: _mode(rig) == HOLD, 15.0), "no Hold after takeoff"
    rig.run(1.0)
    assert rig.position().z == pytest.approx(-2.5, abs=0.2)  # MIS_TAKEOFF_ALT


def test_gps_vehicle_reports_global_position_home_and_gps_like_px4_sitl():
    rig = SimRig()
    _stream_everything(rig)
    rig.run(1.0)
    status = rig.latest("SYS_STATUS")
    gps = m.MAV_SYS_STATUS_SENSOR_GPS
    # MAVSDK: health.is_global_position_ok = GPS bit present and healthy
    assert status.onboard_control_sensors_present & gps and status.onboard_control_sensors_health & gps
    home = rig.latest("HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
    pos = rig.latest("GLOBAL_POSITION_INT")
    assert pos.lat * 1e-7 == pytest.approx(HOME[0], abs=1e-6) and pos.lon * 1e-7 == pytest.approx(HOME[1], abs=1e-6)
    assert pos.alt == pytest.approx(488000, abs=100) and abs(pos.relative_alt) < 100
    raw = rig.latest("GPS_RAW_INT")
    assert raw.fix_type == m.GPS_FIX_TYPE_3D_FIX and raw.satellites_visible >= 6
    assert rig.command(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN).result == 0
    origin = rig.wait("GPS_GLOBAL_ORIGIN", since=rig.mark)
    assert (origin.latitude, origin.longitude, origin.altitude) == (473977420, 85455940, 488000)


def test_mocap_only_vehicle_has_global_position_only_after_set_gps_global_origin():
    """The indoor rig (no GPS): no GPS bit, no GLOBAL_POSITION_INT, no HOME_POSITION, Hold and RTL
    refused for want of a global position — until a ground station sets the EKF origin."""
    rig = SimRig(gps=False)
    _stream_everything(rig)
    rig.run(1.0)
    assert not rig.latest("SYS_STATUS").onboard_control_sensors_present & m.MAV_SYS_STATUS_SENSOR_GPS
    assert not rig.messages("GLOBAL_POSITION_INT") and not rig.messages("HOME_POSITION")
    assert not rig.messages("GPS_RAW_INT")
    for mode, label in ((3, "Hold"), (5, "Return")):
        mark = len(rig.log)
        ack = rig.command(176, 1, 4, mode)
        assert ack.result == m.MAV_RESULT_TEMPORARILY_REJECTED
        rig.run(0.1)
        texts = _texts(rig, mark)
        assert f"Switching to {label} is currently not possible" in texts
        assert "No valid global position estimate" in texts
    # the station's SET_GPS_GLOBAL_ORIGIN (EKF2 with external vision)
    rig.send(rig.mav.set_gps_global_origin_encode(1, 473000000, 85000000, 500000, 0))
    origin = rig.wait("GPS_GLOBAL_ORIGIN")
    assert (origin.latitude, origin.longitude, origin.altitude) == (473000000, 85000000, 500000)
    assert rig.wait("GLOBAL_POSITION_INT", timeout=1.0) is not None
    home = rig.wait("HOME_POSITION", timeout=3.0)
    assert home.latitude == pytest.approx(473000000, abs=20) and home.altitude == pytest.approx(500000, abs=50)
    assert not rig.latest("SYS_STATUS").onboard_control_sensors_present & m.MAV_SYS_STATUS_SENSOR_GPS
    assert rig.command(176, 1, 4, 3).result == 0  # Hold now available


def test_mode_requirements_refusals_carry_px4_reasons():
    rig = SimRig()
    mark = len(rig.log)
    assert rig.command(176, 1, 4, 4).result == m.MAV_RESULT_TEMPORARILY_REJECTED  # Mission: none uploaded
    rig.run(0.1)
    assert "No mission available" in _texts(rig, mark)
    assert rig.command(176, 1, 4, 6).result == 0  # Land (on the ground): allowed ...
    mark = len(rig.log)
    assert rig.command(400, 1).result == m.MAV_RESULT_TEMPORARILY_REJECTED  # ... but not to arm in
    rig.run(0.1)
    assert any("Mode not suitable for arming" in t for t in _texts(rig, mark))


def test_offboard_loss_without_global_position_falls_back_past_hold_and_return_to_land():
    """COM_OBL_RC_ACT 0 asks for Hold; on the mocap-only vehicle Hold and Return cannot run, so
    PX4's fallback chain (Hold → Return → Land) lands it."""
    rig = SimRig(gps=False)
    rig.fly_offboard_to_altitude(2.0)
    assert _mode(rig) == OFFBOARD
    mark = len(rig.log)
    rig.stream = None
    assert _run_until(rig, lambda: _mode(rig) == LAND, 3.0)
    assert "Failsafe: offboard signal lost - Land" in _texts(rig, mark)
    assert _run_until(rig, lambda: not rig.latest("HEARTBEAT").base_mode & 128, 20.0), "not landed and disarmed"


def test_offboard_loss_with_gps_holds():
    rig = SimRig()
    rig.fly_offboard_to_altitude(2.0)
    mark = len(rig.log)
    rig.stream = None
    assert _run_until(rig, lambda: _mode(rig) == HOLD, 3.0)
    assert "Failsafe: offboard signal lost - Hold" in _texts(rig, mark)


def test_takeoff_reposition_and_rtl_land_at_home():
    rig = SimRig()
    _stream_everything(rig)
    _takeoff(rig)
    # DO_REPOSITION (MAVSDK goto_location): 8 m north, 4 m above home, AMSL altitude
    lat = HOME[0] + math.degrees(8.0 / 6371000.0)
    ack = rig.command(m.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, HOME[1], HOME[2] + 4.0)
    assert ack.result == 0 and _mode(rig) == HOLD
    rig.run(8.0)
    p = rig.position()
    assert (p.x, p.y, p.z) == pytest.approx((8.0, 0.0, -4.0), abs=0.3)
    # RTL: the RTL_CONE_ANG 45° cone lowers RTL_RETURN_ALT (60 m) to the 8 m distance; home, land, disarm
    assert rig.command(m.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == 0
    assert _mode(rig) == RTL
    max_alt = 0.0

    def done():
        nonlocal max_alt
        max_alt = max(max_alt, -rig.position().z)
        return not rig.latest("HEARTBEAT").base_mode & 128
    assert _run_until(rig, done, 40.0), "RTL did not land and disarm"
    p = rig.position()
    assert math.hypot(p.x, p.y) < 0.5 and p.z > -0.1
    assert 7.5 < max_alt < 8.8
    assert rig.latest("EXTENDED_SYS_STATE").landed_state == m.MAV_LANDED_STATE_ON_GROUND


def test_rtl_refused_without_home_and_takeoff_needs_local_position_only():
    rig = SimRig(gps=False)
    assert rig.command(400, 1).result == 0
    assert rig.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan).result == 0
    assert _run_until(rig, lambda: rig.position().z < -2.3, 10.0)
    rig.run(2.0)
    # no global position: Takeoff cannot hand over to Hold; it holds in Takeoff
    assert _mode(rig) == (4 << 16) | (2 << 24)
    assert rig.command(m.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == m.MAV_RESULT_TEMPORARILY_REJECTED


# ---------------------------------------------------------------------------------------- missions
def _item(seq: int, command: int, north: float = 0.0, east: float = 0.0, rel_alt: float = 5.0, p1: float = 0.0,
          p2: float = 0.0, frame: int = m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    lat = HOME[0] + math.degrees(north / 6371000.0)
    lon = HOME[1] + math.degrees(east / (6371000.0 * math.cos(math.radians(HOME[0]))))
    return (1, 1, seq, frame, command, 0, 1, p1, p2, 0.0, math.nan, int(round(lat * 1e7)), int(round(lon * 1e7)),
            rel_alt, 0)


def _upload(rig: SimRig, items: list[tuple]) -> int:
    """The pymavlink side of the mission upload; returns the MISSION_ACK type."""
    rig.send(rig.mav.mission_count_encode(1, 1, len(items), 0))
    sent = 0
    end = rig.t + 10.0
    while rig.t < end:
        for msg in rig.tick():
            if msg.get_type() == "MISSION_REQUEST_INT":
                assert (msg.target_system, msg.target_component) == (245, 190)
                rig.send(rig.mav.mission_item_int_encode(*items[msg.seq]))
                sent += 1
            elif msg.get_type() == "MISSION_ACK":
                assert sent >= len(items) or msg.type != 0
                return msg.type
    raise AssertionError("no MISSION_ACK")


def _download(rig: SimRig) -> list:
    rig.send(rig.mav.mission_request_list_encode(1, 1, 0))
    count = rig.wait("MISSION_COUNT").count
    items = []
    for seq in range(count):
        rig.send(rig.mav.mission_request_int_encode(1, 1, seq, 0))
        items.append(rig.wait("MISSION_ITEM_INT", lambda i, s=seq: i.seq == s))
    rig.send(rig.mav.mission_ack_encode(1, 1, 0, 0))
    return items


def test_mission_upload_download_clear_round_trip():
    rig = SimRig()
    items = [_item(0, m.MAV_CMD_NAV_TAKEOFF, rel_alt=3.0), _item(1, m.MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 5.0, p1=1.0),
             _item(2, m.MAV_CMD_DO_CHANGE_SPEED, p2=3.0, frame=m.MAV_FRAME_MISSION),
             _item(3, m.MAV_CMD_NAV_LAND, 10.0, 5.0, 0.0)]
    assert _upload(rig, items) == m.MAV_MISSION_ACCEPTED
    back = _download(rig)
    assert [(i.seq, i.command, i.frame, i.x, i.y) for i in back] == [(t[2], t[4], t[3], t[11], t[12]) for t in items]
    assert back[1].param1 == 1.0 and back[2].param2 == 3.0 and back[1].z == pytest.approx(5.0)
    assert back[0].current == 1 and back[1].current == 0
    # a lost MISSION_ITEM_INT is re-requested (PX4's retry) and the upload still completes
    rig.send(rig.mav.mission_count_encode(1, 1, 2, 0))
    assert rig.wait("MISSION_REQUEST_INT", lambda r: r.seq == 0) is not None
    again = rig.wait("MISSION_REQUEST_INT", lambda r: r.seq == 0, timeout=1.0)
    assert again is not None, "no re-request after the retry timeout"
    rig.send(rig.mav.mission_item_int_encode(*items[0]))
    assert rig.wait("MISSION_REQUEST_INT", lambda r: r.seq == 1) is not None
    rig.send(rig.mav.mission_item_int_encode(*items[1]))
    assert rig.wait("MISSION_ACK").type == m.MAV_MISSION_ACCEPTED
    assert len(_download(rig)) == 2
    # an unsupported command is refused with PX4's result
    bad = [_item(0, 31999)]
    assert _upload(rig, bad) == m.MAV_MISSION_UNSUPPORTED
    assert len(_download(rig)) == 2  # the old mission stays
    rig.send(rig.mav.mission_clear_all_encode(1, 1, 0))
    assert rig.wait("MISSION_ACK").type == m.MAV_MISSION_ACCEPTED
    assert _download(rig) == []


def test_mission_flies_takeoff_waypoints_and_land():
    rig = SimRig()
    _stream_everything(rig)
    items = [_item(0, m.MAV_CMD_NAV_TAKEOFF, rel_alt=3.0),
             _item(1, m.MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 5.0, p1=1.0),
             _item(2, m.MAV_CMD_NAV_WAYPOINT, 10.0, 10.0, 5.0),
             _item(3, m.MAV_CMD_NAV_LAND, 0.0, 10.0, 0.0)]
    assert _upload(rig, items) == m.MAV_MISSION_ACCEPTED
    assert rig.command(400, 1).result == 0
    assert rig.command(176, 1 | 128, 4, 4).result == 0
    track = []

    def finished():
        p = rig.position()
        track.append((p.x, p.y, p.z))
        return not rig.latest("HEARTBEAT").base_mode & 128
    assert _run_until(rig, finished, 90.0), "mission did not end landed and disarmed"
    reached = [msg.seq for msg in rig.messages("MISSION_ITEM_REACHED")]
    assert reached == [0, 1, 2, 3]
    assert any(c.seq == 2 and c.mission_state == m.MISSION_STATE_ACTIVE for c in rig.messages("MISSION_CURRENT"))

    def closest(target):
        return min(math.dist(p, target) for p in track)
    assert closest((0.0, 0.0, -3.0)) < 0.5
    assert closest((10.0, 0.0, -5.0)) < 1.0 and closest((10.0, 10.0, -5.0)) < 1.0
    p = rig.position()
    assert (p.x, p.y) == pytest.approx((0.0, 10.0), abs=0.5) and p.z > -0.1
    assert min(z for _, _, z in track) > -5.6  # no overshoot past the mission altitude


def test_mission_rtl_item_hands_over_to_return_mode():
    rig = SimRig()
    items = [_item(0, m.MAV_CMD_NAV_WAYPOINT, 6.0, 0.0, 4.0), _item(1, m.MAV_CMD_NAV_RETURN_TO_LAUNCH, rel_alt=0.0)]
    assert _upload(rig, items) == m.MAV_MISSION_ACCEPTED
    assert rig.command(400, 1).result == 0
    assert rig.command(176, 1 | 128, 4, 4).result == 0
    modes = []

    def finished():
        mode = _mode(rig)
        if not modes or modes[-1] != mode:
            modes.append(mode)
        return not rig.latest("HEARTBEAT").base_mode & 128
    assert _run_until(rig, finished, 60.0)
    assert modes[:2] == [MISSION, RTL]
    # PX4 ≥ 1.16 (and MAVSDK's mission progress): the RTL item is reached and the mission complete
    assert [msg.seq for msg in rig.messages("MISSION_ITEM_REACHED")] == [0, 1]
    assert rig.latest("MISSION_CURRENT").mission_state == m.MISSION_STATE_COMPLETE
    p = rig.position()
    assert math.hypot(p.x, p.y) < 0.5


def test_mission_cleared_in_flight_loiters():
    rig = SimRig()
    assert _upload(rig, [_item(0, m.MAV_CMD_NAV_WAYPOINT, 30.0, 0.0, 4.0)]) == m.MAV_MISSION_ACCEPTED
    assert rig.command(400, 1).result == 0
    assert rig.command(176, 1 | 128, 4, 4).result == 0
    rig.run(6.0)
    assert rig.position().z < -2.0 and _mode(rig) == MISSION
    rig.send(rig.mav.mission_clear_all_encode(1, 1, 0))
    assert rig.wait("MISSION_ACK").type == m.MAV_MISSION_ACCEPTED
    rig.run(0.2)
    assert _mode(rig) == HOLD and rig.latest("HEARTBEAT").system_status == m.MAV_STATE_ACTIVE
