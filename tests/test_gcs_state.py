"""VehicleState: PX4 custom_mode decoding, per-field receive times, hostile values rejected."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs.link.state import (MAV_SYS_STATUS_PREARM_CHECK, VehicleState, px4_custom_mode,  # noqa: E402
                            px4_mode_name)

MAV = mavlink.MAVLink(None, 1, 1)


def test_px4_custom_mode_decoding_matches_the_reference_values():
    assert px4_mode_name(393216) == "OFFBOARD"            # 6 << 16
    assert px4_mode_name(50593792) == "HOLD"              # 4 << 16 | 3 << 24
    assert px4_mode_name((4 << 16) | (6 << 24)) == "LAND"
    assert px4_mode_name((4 << 16) | (2 << 24)) == "TAKEOFF"
    assert px4_mode_name((4 << 16) | (5 << 24)) == "RTL"
    assert px4_mode_name(1 << 16) == "MANUAL"
    assert px4_mode_name(3 << 16) == "POSCTL"
    assert px4_mode_name(2 << 16) == "ALTCTL"
    assert px4_mode_name(7 << 16) == "STABILIZED"
    assert px4_mode_name(99 << 16) == "UNKNOWN(99,0)"
    assert px4_mode_name(6 << 16, base_mode=0) == "UNKNOWN"  # custom mode not enabled
    for name in ("OFFBOARD", "HOLD", "LAND", "TAKEOFF", "MANUAL", "POSCTL", "RTL", "MISSION"):
        assert px4_mode_name(px4_custom_mode(name)) == name


def test_heartbeat_sets_mode_armed_and_age():
    st = VehicleState()
    assert math.isinf(st.age("heartbeat", 0.0))
    hb = MAV.heartbeat_encode(2, 12, 1 | 128, px4_custom_mode("OFFBOARD"), 4)
    assert st.update(hb, 10.0)
    assert st.armed and st.flight_mode == "OFFBOARD" and st.system_status == "ACTIVE"
    assert st.age("heartbeat", 10.75) == 0.75
    st.update(MAV.heartbeat_encode(2, 12, 1, px4_custom_mode("HOLD"), 3), 11.0)
    assert not st.armed and st.flight_mode == "HOLD" and st.system_status == "STANDBY"
    # a GCS heartbeat on the same link does not overwrite the vehicle's mode
    st.update(MAV.heartbeat_encode(6, 8, 0, 0, 4), 12.0)
    assert st.flight_mode == "HOLD" and st.age("heartbeat", 12.0) == 1.0


def test_position_attitude_battery_landed_home_statustext():
    st = VehicleState()
    st.update(MAV.local_position_ned_encode(1000, 1.0, -2.0, -3.0, 0.1, 0.2, -0.3), 1.0)
    assert st.position_ned == (1.0, -2.0, -3.0)
    assert max(abs(a - b) for a, b in zip(st.velocity_ned, (0.1, 0.2, -0.3))) < 1e-6
    c, s = math.cos(0.25), math.sin(0.25)  # yaw 0.5 rad
    st.update(MAV.attitude_quaternion_encode(1000, c, 0.0, 0.0, s, 0.0, 0.0, 0.1), 1.1)
    assert abs(st.yaw - 0.5) < 1e-6 and abs(st.attitude_rpy[2] - 0.5) < 1e-6
    st.update(MAV.extended_sys_state_encode(0, 2), 1.2)
    assert st.landed_state == "IN_AIR"
    st.update(MAV.sys_status_encode(0xFF, 0xFF, 0xFF | MAV_SYS_STATUS_PREARM_CHECK, 300, 15800, 1234, 77,
                                    0, 0, 0, 0, 0, 0), 1.3)
    assert st.battery_v == 15.8 and st.battery_remaining == 0.77 and st.ready_to_arm
    assert abs(st.battery_current_A - 12.34) < 1e-9
    st.update(MAV.home_position_encode(0, 0, 0, 0.0, 0.0, 0.5, [1, 0, 0, 0], 0, 0, 0), 1.4)
    assert st.home_ned == (0.0, 0.0, 0.5)
    st.update(MAV.statustext_encode(4, b"Preflight Fail: no position"), 1.5)
    assert st.statustexts[-1].text == "Preflight Fail: no position" and st.statustexts[-1].severity == 4
    assert st.age("position", 2.0) == 1.0 and st.age("battery", 2.0) == 0.7


def test_unhealthy_sensor_names_and_prearm_bit():
    st = VehicleState()
    st.update(MAV.sys_status_encode(1 | 2 | 128, 1 | 2 | 128, 1 | 2, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0), 0.0)
    assert st.unhealthy_sensors() == ["vision position"]
    assert not st.ready_to_arm
    assert st.battery_v is None  # 0xFFFF = unknown voltage


def test_non_finite_and_non_unit_values_change_nothing():
    st = VehicleState()
    st.update(MAV.local_position_ned_encode(0, 1.0, 2.0, -1.0, 0, 0, 0), 1.0)
    assert not st.update(MAV.local_position_ned_encode(0, float("nan"), 2.0, -1.0, 0, 0, 0), 2.0)
    assert not st.update(MAV.local_position_ned_encode(0, 1.0, float("inf"), -1.0, 0, 0, 0), 2.0)
    assert st.position_ned == (1.0, 2.0, -1.0) and st.age("position", 2.0) == 1.0
    assert not st.update(MAV.attitude_quaternion_encode(0, 0.0, 0.0, 0.0, 0.0, 0, 0, 0), 2.0)
    assert not st.update(MAV.attitude_quaternion_encode(0, float("nan"), 0.0, 0.0, 0.0, 0, 0, 0), 2.0)
    assert st.q_wxyz is None and st.rejected == 4
