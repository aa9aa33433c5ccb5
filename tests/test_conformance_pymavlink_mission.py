"""A pymavlink mission round trip against `plant-sim serve` over real UDP, as a script using pymavlink's
own waypoint container (mavwp.MAVWPLoader) would do it: upload with MISSION_COUNT → MISSION_REQUEST_INT
→ MISSION_ITEM_INT → MISSION_ACK, download with MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT
→ MISSION_ITEM_INT (and the legacy MISSION_REQUEST → float MISSION_ITEM), clear with MISSION_CLEAR_ALL."""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil, mavwp

from tests.test_sim_mavlink_udp import connect, start_serve, stop

pytestmark = [pytest.mark.conformance, pytest.mark.e2e]
m = mavutil.mavlink


def _recv(conn, kind: str, timeout: float = 3.0, pred=lambda msg: True):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and pred(msg):
            return msg
    return None


def test_pymavlink_mission_upload_download_clear(udp_ports):
    api, remote = udp_ports(2)
    sim, _ = start_serve("--api-port", str(api), "--api-remote", str(remote), "--gcs-port", "0", "--duration", "60")
    conn = connect(remote)
    try:
        assert conn.wait_heartbeat(timeout=10) is not None
        loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
        points = [(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 5.0), (m.MAV_CMD_NAV_WAYPOINT, 473979420, 85455940, 10.0),
                  (m.MAV_CMD_NAV_WAYPOINT, 473979420, 85458940, 10.0), (m.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0)]
        for seq, (cmd, lat, lon, alt) in enumerate(points):
            loader.add(m.MAVLink_mission_item_int_message(1, 1, seq, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd,
                                                          int(seq == 0), 1, 0, 0, 0, float("nan"), lat, lon, alt))
        conn.mav.mission_count_send(1, 1, loader.count(), 0)
        asked = []
        ack = None
        end = time.monotonic() + 10
        while ack is None and time.monotonic() < end:
            msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True,
                                  timeout=0.5)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                ack = msg
            else:
                asked.append(msg.seq)
                conn.mav.send(loader.wp(msg.seq))
        assert ack is not None and ack.type == m.MAV_MISSION_ACCEPTED
        assert asked == [0, 1, 2, 3]  # PX4 asks with MISSION_REQUEST_INT, in order, once each

        conn.mav.mission_request_list_send(1, 1, 0)
        count = _recv(conn, "MISSION_COUNT")
        assert count is not None and count.count == 4
        back = []
        for seq in range(count.count):
            conn.mav.mission_request_int_send(1, 1, seq, 0)
            back.append(_recv(conn, "MISSION_ITEM_INT", pred=lambda i, s=seq: i.seq == s))
        conn.mav.mission_ack_send(1, 1, m.MAV_MISSION_ACCEPTED, 0)
        assert [(i.command, i.x, i.y, round(i.z, 3)) for i in back] == [(c, x, y, z) for c, x, y, z in points]
        # the legacy float protocol (old pymavlink scripts, MAVProxy's wp module)
        conn.mav.mission_request_send(1, 1, 1, 0)
        legacy = _recv(conn, "MISSION_ITEM", pred=lambda i: i.seq == 1)
        assert legacy is not None and legacy.x == pytest.approx(47.397942, abs=1e-6)
        assert legacy.frame == m.MAV_FRAME_GLOBAL_RELATIVE_ALT

        conn.mav.mission_clear_all_send(1, 1, 0)
        assert _recv(conn, "MISSION_ACK").type == m.MAV_MISSION_ACCEPTED
        conn.mav.mission_request_list_send(1, 1, 0)
        assert _recv(conn, "MISSION_COUNT").count == 0
    finally:
        conn.close()
        code, _ = stop(sim)
    assert code == 0
