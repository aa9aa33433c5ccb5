"""The simulated PX4 on the wire, in process on a simulated clock (real MAVLink bytes through a
MemoryPipe, decoded by pymavlink as an independent client): commands and ACKs, type_mask cases,
offboard entry/loss, hold/land/disarm, parameters, telemetry rates."""

from __future__ import annotations

import dataclasses
import math
import os

import pytest

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import common as m  # noqa: E402

from plant_sim.autopilot.params_store import ParamStore  # noqa: E402
from plant_sim.link import LinkImpairment, MemoryPipe  # noqa: E402
from plant_sim.params import load_vehicle  # noqa: E402
from plant_sim.runtime import SimRuntime  # noqa: E402
from plant_sim.vehicle import SimVehicle  # noqa: E402

OFFBOARD = 6 << 16
HOLD = (4 << 16) | (3 << 24)
LAND = (4 << 16) | (6 << 24)
TAKEOFF = (4 << 16) | (2 << 24)
MANUAL = 1 << 16


class SimRig:
    """A ground-station stand-in (pymavlink encoder/decoder) wired to SimRuntime by a MemoryPipe."""

    def __init__(self, *, uplink: LinkImpairment | None = None, downlink: LinkImpairment | None = None,
                 seed: int = 0, params: ParamStore | None = None, vehicle: str = "mk_quad", gps: bool = True) -> None:
        vehicle_params = load_vehicle(vehicle)
        if not gps:  # the paper's indoor rig: mocap only
            vehicle_params = dataclasses.replace(vehicle_params, gps=False)
        self.vehicle = SimVehicle(vehicle_params, seed=seed)
        self.gcs, vehicle_end = MemoryPipe.pair(lambda: self.vehicle.t, uplink or LinkImpairment(),
                                                downlink or LinkImpairment())
        self.rt = SimRuntime.build(self.vehicle, {"api": vehicle_end}, params=params)
        self.mav = m.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.log: list[tuple[float, object]] = []
        self.stream = None  # a callable sending one setpoint per tick, or None
        self.mark = 0  # log index when the last command was sent

    @property
    def t(self) -> float:
        return self.vehicle.t

    def send(self, msg) -> None:
        self.gcs.send(msg.pack(self.mav))

    def send_raw(self, data: bytes) -> None:
        self.gcs.send(data)

    def tick(self, dt: float = 0.02) -> list:
        if self.stream is not None:
            self.stream()
        self.rt.run_until(self.t + dt)
        new = []
        for data in self.gcs.recv():
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() != "BAD_DATA":
                    new.append(msg)
                    self.log.append((self.t, msg))
        return new

    def run(self, seconds: float) -> None:
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.tick()

    def wait(self, mtype: str, pred=lambda msg: True, timeout: float = 2.0, since: int | None = None):
        """First matching message received after log index ``since`` (default: from now on)."""
        if since is not None:
            for _, msg in self.log[since:]:
                if msg.get_type() == mtype and pred(msg):
                    return msg
        end = self.t + timeout
        while self.t < end - 1e-9:
            for msg in self.tick():
                if msg.get_type() == mtype and pred(msg):
                    return msg
        return None

    def latest(self, mtype: str):
        for _, msg in reversed(self.log):
            if msg.get_type() == mtype:
                return msg
        return None

    def messages(self, mtype: str, since: float = -1.0) -> list:
        return [msg for t, msg in self.log if msg.get_type() == mtype and t > since]

    def command(self, command: int, *params: float, timeout: float = 1.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mark = len(self.log)
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))
        return self.wait("COMMAND_ACK", lambda a: a.command == command, timeout)

    def attitude_setpoint(self, thrust: float, q=(1.0, 0.0, 0.0, 0.0), type_mask: int = 7, rates=(0.0, 0.0, 0.0),
                          target=(1, 1)):
        self.send(self.mav.set_attitude_target_encode(int(self.t * 1000), target[0], target[1], type_mask,
                                                      list(q), rates[0], rates[1], rates[2], thrust))

    def stream_attitude(self, thrust: float, **kw) -> None:
        self.stream = lambda: self.attitude_setpoint(thrust, **kw)

    def position(self):
        return self.latest("LOCAL_POSITION_NED")

    def heartbeat(self):
        return self.wait("HEARTBEAT", timeout=1.5)

    def hover_thrust(self) -> float:
        return self.vehicle.hover_thrust_norm()

    def fly_offboard_to_altitude(self, altitude_m: float = 2.0) -> None:
        """Arm, stream attitude setpoints, enter OFFBOARD and climb to ``altitude_m`` with a
        ground-station-side PD on altitude (level attitude, thrust around hover)."""
        hover = self.hover_thrust()
        self.stream_attitude(hover * 0.5)
        self.run(0.5)
        assert self.command(400, 1).result == 0
        assert self.command(176, 1 | 128, 6, 0).result == 0

        def altitude_pd():
            lp = self.position()
            error = altitude_m + lp.z  # altitude error, m (z down)
            thrust = hover * (1.0 + 0.25 * max(min(error, 1.0), -1.0) + 0.35 * lp.vz)
            self.attitude_setpoint(min(max(thrust, 0.0), 1.0))

        self.stream = altitude_pd
        self.run(6.0)
        lp = self.position()
        assert abs(-lp.z - altitude_m) < 0.3 and abs(lp.vz) < 0.2, f"did not settle at {altitude_m} m: {lp}"


@pytest.fixture
def rig() -> SimRig:
    r = SimRig()
    r.run(0.5)
    return r


def test_heartbeat_identifies_px4_quadrotor_and_packs_mode(rig: SimRig):
    hb = rig.heartbeat()
    assert hb is not None
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == m.MAV_TYPE_QUADROTOR and hb.autopilot == m.MAV_AUTOPILOT_PX4
    assert hb.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == MANUAL and hb.system_status == m.MAV_STATE_STANDBY
    assert rig.command(400, 1).result == m.MAV_RESULT_ACCEPTED
    hb = rig.wait("HEARTBEAT", lambda h: h.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED, timeout=0.5, since=rig.mark)
    assert hb is not None and hb.system_status == m.MAV_STATE_ACTIVE
    # a mode change shows in the next heartbeat without waiting for the 1 Hz slot
    assert rig.command(176, 1 | 128, 4, 3).result == m.MAV_RESULT_ACCEPTED
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == HOLD, timeout=0.1, since=rig.mark) is not None


def test_every_command_long_gets_an_ack_from_1_1(rig: SimRig):
    cases = [
        (m.MAV_CMD_REQUEST_MESSAGE, (m.MAVLINK_MSG_ID_AUTOPILOT_VERSION,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_REQUEST_MESSAGE, (m.MAVLINK_MSG_ID_HOME_POSITION,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_REQUEST_MESSAGE, (9999,), m.MAV_RESULT_UNSUPPORTED),
        (m.MAV_CMD_SET_MESSAGE_INTERVAL, (m.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e6), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_SET_MESSAGE_INTERVAL, (m.MAVLINK_MSG_ID_RAW_IMU, 1e6), m.MAV_RESULT_UNSUPPORTED),
        (m.MAV_CMD_GET_MESSAGE_INTERVAL, (m.MAVLINK_MSG_ID_LOCAL_POSITION_NED,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_DO_SET_MODE, (1, 4, 3), m.MAV_RESULT_ACCEPTED),            # Hold (on the ground)
        (m.MAV_CMD_DO_SET_MODE, (1, 6, 0), m.MAV_RESULT_TEMPORARILY_REJECTED),  # OFFBOARD, no stream
        (m.MAV_CMD_DO_SET_MODE, (1, 4, 4), m.MAV_RESULT_TEMPORARILY_REJECTED),  # MISSION: no mission
            (m.MAV_CMD_DO_SET_MODE, (1, 4, 7), m.MAV_RESULT_UNSUPPORTED),         # AUTO.FOLLOW_TARGET: not implemented
        (m.MAV_CMD_DO_SET_MODE, (1, 1, 0), m.MAV_RESULT_ACCEPTED),            # back to MANUAL
        (m.MAV_CMD_COMPONENT_ARM_DISARM, (1,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_COMPONENT_ARM_DISARM, (0,), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_NAV_LAND, (), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, math.nan), m.MAV_RESULT_ACCEPTED),
        (m.MAV_CMD_DO_SET_SERVO, (1, 1500), m.MAV_RESULT_UNSUPPORTED),
        (m.MAV_CMD_PREFLIGHT_CALIBRATION, (), m.MAV_RESULT_UNSUPPORTED),
    ]
    for command, params, expected in cases:
        ack = rig.command(command, *params)
        assert ack is not None, f"no ACK for command {command}"
        assert (ack.get_srcSystem(), ack.get_srcComponent()) == (1, 1)
        assert (ack.target_system, ack.target_component) == (245, 190)
        assert ack.result == expected, f"command {command} {params}: result {ack.result}, expected {expected}"
    assert rig.messages("AUTOPILOT_VERSION")
    av = rig.latest("AUTOPILOT_VERSION")
    assert av.capabilities & m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & m.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert rig.messages("HOME_POSITION")
    assert rig.messages("MESSAGE_INTERVAL")[-1].interval_us == 20000
    # COMMAND_INT is answered too; commands for another system are ignored (no ACK)
    rig.send(rig.mav.command_int_encode(1, 1, 0, m.MAV_CMD_DO_SET_SERVO, 0, 0, 1, 1500, 0, 0, 0, 0, 0))
    assert rig.wait("COMMAND_ACK", lambda a: a.command == m.MAV_CMD_DO_SET_SERVO).result == m.MAV_RESULT_UNSUPPORTED
    rig.send(rig.mav.command_long_encode(7, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert rig.wait("COMMAND_ACK", timeout=0.5) is None
    assert rig.rt.endpoint.stats()["wrong_target"] >= 1


def test_set_message_interval_changes_stream_rates(rig: SimRig):
    def count(mtype: str, seconds: float = 2.0) -> int:
        start = rig.t
        rig.run(seconds)
        return len(rig.messages(mtype, since=start))

    assert 95 <= count("LOCAL_POSITION_NED") <= 101  # 50 Hz default
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 100000)  # 10 Hz
    assert 19 <= count("LOCAL_POSITION_NED") <= 21
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1)  # off
    assert count("LOCAL_POSITION_NED") == 0
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 0)  # default
    assert 95 <= count("LOCAL_POSITION_NED") <= 101
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_VFR_HUD, 200000)  # not a default stream
    assert 9 <= count("VFR_HUD") <= 11


def test_sys_status_health_bits_and_prearm(rig: SimRig):
    st = rig.wait("SYS_STATUS")
    for bit in (m.MAV_SYS_STATUS_SENSOR_3D_GYRO, m.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                m.MAV_SYS_STATUS_SENSOR_VISION_POSITION, m.MAV_SYS_STATUS_PREARM_CHECK):
        assert st.onboard_control_sensors_present & bit
        assert st.onboard_control_sensors_health & bit
    assert st.voltage_battery > 10000  # mV
    assert 0 <= st.battery_remaining <= 100
    ext = rig.wait("EXTENDED_SYS_STATE")
    assert ext.landed_state == m.MAV_LANDED_STATE_ON_GROUND
    lp = rig.wait("LOCAL_POSITION_NED")
    assert abs(lp.z) < 0.05 and abs(lp.vz) < 0.2
    aq = rig.wait("ATTITUDE_QUATERNION")
    assert abs(math.sqrt(aq.q1 ** 2 + aq.q2 ** 2 + aq.q3 ** 2 + aq.q4 ** 2) - 1.0) < 1e-4
    assert rig.wait("BATTERY_STATUS", timeout=2.5) is not None


def test_offboard_available_after_one_recent_setpoint_as_px4_commander(rig: SimRig):
    """PX4 (commander offboardCheck.cpp): OFFBOARD is available while the latest offboard setpoint is
    younger than COM_OF_LOSS_T (1 s); one setpoint is enough (MAVSDK's examples set one and call
    start() at once). Older than that: refused, with PX4's reason."""
    ack = rig.command(176, 1, 6, 0)
    assert ack.result == m.MAV_RESULT_TEMPORARILY_REJECTED
    texts = [s.text for s in rig.messages("STATUSTEXT")]
    assert "Switching to Offboard is currently not possible" in texts and "No offboard signal" in texts
    rig.attitude_setpoint(0.3)          # one setpoint, 1.2 s ago: too old
    rig.run(1.2)
    assert rig.command(176, 1, 6, 0).result == m.MAV_RESULT_TEMPORARILY_REJECTED
    rig.attitude_setpoint(0.3)          # one setpoint, just now: enough
    rig.run(0.05)
    assert rig.command(176, 1, 6, 0).result == m.MAV_RESULT_ACCEPTED
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == OFFBOARD, since=rig.mark) is not None
    # SET_MODE (the message) is handled the same way
    rig.send(rig.mav.set_mode_encode(1, 1, HOLD))
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == HOLD) is not None


def test_offboard_position_setpoint_needs_a_local_position():
    """A position setpoint makes OFFBOARD available only with a valid local position (offboardCheck.cpp)."""
    from plant_sim.autopilot.commander import Commander, FlightMode, OffboardPosition
    from plant_sim.telemetry import LocalEstimate

    class Still:
        t = 0.0

    nan = math.nan
    estimate = LocalEstimate()
    commander = Commander(Still(), estimate=estimate)
    commander.service_t = 1.0
    commander.offboard_position_setpoint(OffboardPosition((0.0, 0.0, -1.0), (nan,) * 3, (nan,) * 3, 0.0, nan))
    assert not estimate.valid(1.0) and not commander.offboard_available(1.0)
    outcome = commander.request_mode(FlightMode.OFFBOARD)
    assert outcome.result == m.MAV_RESULT_TEMPORARILY_REJECTED and "local position" in outcome.reason


def test_throttle_ignored_or_wrong_target_is_not_proof_of_life(rig: SimRig):
    rig.stream_attitude(0.5, type_mask=7 | 64)  # attitude but "throttle ignore"
    rig.run(1.0)
    assert rig.command(176, 1, 6, 0).result == m.MAV_RESULT_TEMPORARILY_REJECTED
    rig.stream_attitude(0.5, target=(9, 1))  # someone else's vehicle
    rig.run(1.0)
    assert rig.command(176, 1, 6, 0).result == m.MAV_RESULT_TEMPORARILY_REJECTED
    stats = rig.rt.endpoint.stats()
    assert stats["throttle_ignored"] >= 45 and stats["wrong_target"] >= 45
    rig.stream_attitude(0.5, target=(0, 0))  # broadcast targets are accepted
    rig.run(0.5)
    assert rig.command(176, 1, 6, 0).result == m.MAV_RESULT_ACCEPTED


def test_type_mask_validation_cases(rig: SimRig):
    ep = rig.rt.endpoint
    hover = rig.hover_thrust()
    rig.fly_offboard_to_altitude(3.0)
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE_TARGET, 20000)
    rig.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, 100000)  # not a fast-mode default
    rig.stream = None

    def applied_after(**kw):
        rig.attitude_setpoint(**kw)
        rig.run(0.06)
        return rig.latest("ATTITUDE_TARGET")

    before = ep.stats()
    t = applied_after(thrust=1.7)  # clamped
    assert t.thrust == pytest.approx(1.0) and ep.stats()["thrust_clamped"] == before["thrust_clamped"] + 1
    t = applied_after(thrust=-0.2)
    assert t.thrust == pytest.approx(0.0)
    applied_after(thrust=0.4)
    t = applied_after(thrust=math.nan)  # NaN thrust: ignored, previous setpoint stays
    assert t.thrust == pytest.approx(0.4) and ep.stats()["nan_fields"] > before["nan_fields"]
    t = applied_after(thrust=0.45, q=(2.0, 0.0, 0.0, 0.0))  # far from unit: invalid attitude
    assert t.thrust == pytest.approx(0.4) and ep.stats()["bad_quaternion"] == before["bad_quaternion"] + 1
    t = applied_after(thrust=0.45, q=(0.0, 0.0, 0.0, 0.0))
    assert t.thrust == pytest.approx(0.4)
    t = applied_after(thrust=0.45, q=(1.04, 0.0, 0.0, 0.0))  # slightly off: normalized, accepted
    assert t.thrust == pytest.approx(0.45) and t.q[0] == pytest.approx(1.0)
    t = applied_after(thrust=0.5, q=(math.nan, 0.0, 0.0, 0.0))
    assert t.thrust == pytest.approx(0.45)
    t = applied_after(thrust=0.5, type_mask=7 | 128)  # attitude and rates ignored: nothing to fly
    assert t.thrust == pytest.approx(0.45)
    t = applied_after(thrust=0.5, type_mask=128, rates=(0.0, 0.0, 0.3))  # rates only
    assert t.thrust == pytest.approx(0.5) and t.type_mask == 128 and t.body_yaw_rate == pytest.approx(0.3)
    t = applied_after(thrust=0.5, type_mask=128, rates=(math.inf, 0.0, 0.0))
    assert t.body_yaw_rate == pytest.approx(0.3)
    t = applied_after(thrust=0.55, type_mask=32)  # thrust_body (3-D thrust) is not supported: refused
    assert t.thrust == pytest.approx(0.5)
    # an attitude is really flown: 10° roll
    s, c = math.sin(math.radians(5.0)), math.cos(math.radians(5.0))
    rig.stream_attitude(hover, q=(c, s, 0.0, 0.0))
    rig.run(1.0)
    att = rig.wait("ATTITUDE")
    assert math.degrees(att.roll) == pytest.approx(10.0, abs=1.5)
    assert ep.stats()["rejected_setpoints"] >= 7


def test_offboard_loss_failsafe_timing_and_hold(rig: SimRig):
    rig = SimRig(uplink=LinkImpairment(delay_s=0.040))
    rig.fly_offboard_to_altitude(2.0)
    last_send = rig.t - 0.02  # the last tick's setpoint was sent at the start of that tick
    rig.stream = None
    hb = rig.wait("HEARTBEAT", lambda h: h.custom_mode == HOLD, timeout=3.0)
    assert hb is not None
    t_switch = rig.t
    z_hold = rig.position().z
    # PX4: COM_OF_LOSS_T = 1 s after the last setpoint *arrived* (sent + 40 ms uplink delay)
    assert 1.0 + 0.04 - 0.03 <= t_switch - last_send <= 1.0 + 0.04 + 0.05
    texts = [s.text for s in rig.messages("STATUSTEXT")]
    assert any("offboard" in t.lower() and "Hold" in t for t in texts)
    assert hb.system_status == m.MAV_STATE_CRITICAL
    # Hold keeps the position onboard
    rig.run(4.0)
    lp = rig.position()
    assert abs(lp.z - z_hold) < 0.5 and abs(lp.x) < 0.3 and abs(lp.y) < 0.3 and abs(lp.vz) < 0.3


def test_offboard_loss_action_land_via_parameter():
    rig = SimRig()
    rig.run(0.3)
    rig.send(rig.mav.param_set_encode(1, 1, b"COM_OBL_RC_ACT", struct_int(4), m.MAV_PARAM_TYPE_INT32))
    pv = rig.wait("PARAM_VALUE", lambda p: p.param_id == "COM_OBL_RC_ACT")
    assert int_of(pv.param_value) == 4
    rig.send(rig.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 0.5, m.MAV_PARAM_TYPE_REAL32))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "COM_OF_LOSS_T").param_value == pytest.approx(0.5)
    rig.fly_offboard_to_altitude(1.5)
    stop = rig.t
    rig.stream = None
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == LAND, timeout=2.0) is not None
    assert 0.45 <= rig.t - stop <= 0.6
    ext = rig.wait("EXTENDED_SYS_STATE", lambda e: e.landed_state == m.MAV_LANDED_STATE_LANDING, timeout=1.5)
    assert ext is not None


def test_land_detects_touchdown_and_disarms(rig: SimRig):
    rig.fly_offboard_to_altitude(2.0)
    assert rig.command(176, 1 | 128, 4, 3).result == 0  # Hold
    rig.stream = None
    rig.run(1.0)
    assert rig.command(m.MAV_CMD_NAV_LAND).result == 0
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == LAND, timeout=0.5, since=rig.mark) is not None
    disarmed = rig.wait("HEARTBEAT", lambda h: not h.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED, timeout=15.0)
    assert disarmed is not None
    assert rig.latest("EXTENDED_SYS_STATE").landed_state == m.MAV_LANDED_STATE_ON_GROUND
    lp = rig.position()
    assert abs(lp.z) < 0.05
    descent = [msg.vz for msg in rig.messages("LOCAL_POSITION_NED") if msg.z < -0.5]
    assert max(descent) == pytest.approx(0.7, abs=0.2)  # MPC_LAND_SPEED
    texts = [s.text for s in rig.messages("STATUSTEXT")]
    assert "Landing detected" in texts and any(t.startswith("Disarmed") for t in texts)


def test_kill_disarms_in_flight_but_normal_disarm_is_refused(rig: SimRig):
    rig.fly_offboard_to_altitude(2.0)
    ack = rig.command(400, 0)  # normal disarm in the air
    assert ack.result == m.MAV_RESULT_TEMPORARILY_REJECTED
    assert rig.rt.commander.armed
    ack = rig.command(400, 0, 21196)  # the kill
    assert ack.result == m.MAV_RESULT_ACCEPTED
    assert not rig.rt.commander.armed and not rig.vehicle.armed
    z0 = rig.position().z
    rig.run(0.4)
    assert rig.position().z > z0 + 0.3  # falling (z down)


def test_arming_refused_with_a_reason(rig: SimRig):
    rig.stream_attitude(0.2)
    rig.run(0.3)
    assert rig.command(176, 1, 6, 0).result == 0  # OFFBOARD while disarmed
    rig.stream = None
    rig.run(1.5)  # stream gone
    ack = rig.command(400, 1)
    assert ack.result == m.MAV_RESULT_TEMPORARILY_REJECTED
    assert any(s.text.startswith("Arming denied") for s in rig.messages("STATUSTEXT"))
    assert not rig.rt.commander.armed
    # the forced arm bypasses the checks
    assert rig.command(400, 1, 21196).result == m.MAV_RESULT_ACCEPTED


def test_takeoff_climbs_to_mis_takeoff_alt_then_holds(rig: SimRig):
    assert rig.command(400, 1).result == 0
    assert rig.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan).result == 0
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == HOLD, timeout=10.0) is not None
    rig.run(3.0)
    lp = rig.position()
    assert -lp.z == pytest.approx(2.5, abs=0.25)
    assert rig.latest("EXTENDED_SYS_STATE").landed_state == m.MAV_LANDED_STATE_IN_AIR


def test_position_setpoints_are_flown_by_the_onboard_controller(rig: SimRig):
    pos_only = 8 | 16 | 32 | 64 | 128 | 256 | 2048  # ignore velocity, acceleration, yaw rate: keep x, y, z, yaw

    def setpoint():
        rig.send(rig.mav.set_position_target_local_ned_encode(int(rig.t * 1000), 1, 1, m.MAV_FRAME_LOCAL_NED,
                                                              pos_only, 1.0, -0.5, -2.0, 0, 0, 0, 0, 0, 0, 0.0, 0))

    rig.stream = setpoint
    rig.run(0.3)
    assert rig.command(400, 1).result == 0
    assert rig.command(176, 1 | 128, 6, 0).result == 0
    rig.run(10.0)
    lp = rig.position()
    assert (lp.x, lp.y, lp.z) == pytest.approx((1.0, -0.5, -2.0), abs=0.1)
    # BODY_NED velocity: 1 m/s "forward" with yaw 0 is north
    vel_only = 1 | 2 | 4 | 64 | 128 | 256 | 1024 | 2048  # velocity only

    def body_velocity():
        rig.send(rig.mav.set_position_target_local_ned_encode(int(rig.t * 1000), 1, 1, m.MAV_FRAME_BODY_NED,
                                                              vel_only, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0))

    rig.stream = body_velocity
    rig.run(3.0)
    lp = rig.position()
    assert lp.vx == pytest.approx(1.0, abs=0.15) and abs(lp.vy) < 0.15
    # an unsupported frame is refused and counted
    before = rig.rt.endpoint.stats()["unsupported_frame"]
    rig.send(rig.mav.set_position_target_local_ned_encode(0, 1, 1, m.MAV_FRAME_GLOBAL, vel_only, 0, 0, 0,
                                                          1, 0, 0, 0, 0, 0, 0, 0))
    rig.tick()
    assert rig.rt.endpoint.stats()["unsupported_frame"] == before + 1


def struct_int(value: int) -> float:
    """PX4 bytewise parameter encoding: an int32's bytes carried in the float field."""
    import struct
    return struct.unpack("<f", struct.pack("<i", value))[0]


def int_of(wire: float) -> int:
    import struct
    return struct.unpack("<i", struct.pack("<f", wire))[0]


def test_parameter_protocol_list_read_set(rig: SimRig):
    rig.send(rig.mav.param_request_list_encode(1, 1))
    rig.run(0.2)
    values = {p.param_id: p for p in rig.messages("PARAM_VALUE")}
    count = next(iter(values.values())).param_count
    assert len(values) == count >= 20
    for name in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "MC_ROLL_P", "MC_ROLLRATE_P", "MPC_XY_P"):
        assert name in values
    assert values["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    assert values["COM_OBL_RC_ACT"].param_type == m.MAV_PARAM_TYPE_INT32
    assert 0.1 < values["MPC_THR_HOVER"].param_value < 0.8
    # read by name and by index
    rig.send(rig.mav.param_request_read_encode(1, 1, b"MPC_XY_P", -1))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_XY_P").param_value == pytest.approx(0.95)
    rig.send(rig.mav.param_request_read_encode(1, 1, b"", values["MPC_Z_P"].param_index))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_Z_P") is not None
    # set: accepted, echoed, applied to the position controller
    rig.send(rig.mav.param_set_encode(1, 1, b"MPC_XY_P", 1.2, m.MAV_PARAM_TYPE_REAL32))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_XY_P").param_value == pytest.approx(1.2)
    assert rig.rt.commander.position_control.params.xy_p == pytest.approx(1.2)
    # MC_* gains are the vehicle's onboard attitude/rate controller's: listed with its values, applied to it
    assert values["MC_ROLL_P"].param_value == pytest.approx(rig.vehicle.px4_params()["MC_ROLL_P"])
    rig.send(rig.mav.param_set_encode(1, 1, b"MC_PITCHRATE_P", 0.12, m.MAV_PARAM_TYPE_REAL32))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MC_PITCHRATE_P").param_value == pytest.approx(0.12)
    assert rig.vehicle.px4_params()["MC_PITCHRATE_P"] == pytest.approx(0.12)
    # out of range: refused with a reason, old value echoed
    rig.send(rig.mav.param_set_encode(1, 1, b"MPC_XY_P", 99.0, m.MAV_PARAM_TYPE_REAL32))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_XY_P").param_value == pytest.approx(1.2)
    assert any("rejected" in s.text for s in rig.messages("STATUSTEXT"))
    # NaN is refused; unknown names are refused and counted
    rig.send(rig.mav.param_set_encode(1, 1, b"MPC_Z_P", math.nan, m.MAV_PARAM_TYPE_REAL32))
    assert rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_Z_P").param_value == pytest.approx(1.0)
    before = rig.rt.endpoint.stats()["param_rejected"]
    rig.send(rig.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, m.MAV_PARAM_TYPE_REAL32))
    rig.run(0.1)
    assert rig.rt.endpoint.stats()["param_rejected"] == before + 1


def test_ping_and_timesync_are_answered(rig: SimRig):
    rig.send(rig.mav.ping_encode(123456, 7, 0, 0))
    pong = rig.wait("PING")
    assert pong.seq == 7 and pong.time_usec == 123456 and (pong.target_system, pong.target_component) == (245, 190)
    rig.send(rig.mav.timesync_encode(0, 987654321))
    ts = rig.wait("TIMESYNC")
    assert ts.ts1 == 987654321 and ts.tc1 == pytest.approx(rig.t * 1e9, abs=0.1e9)


def test_counters_are_visible_over_mavlink(rig: SimRig):
    rig.send_raw(b"\xfd\x09garbage-bytes")
    ack = rig.command(31000)
    assert ack.result == m.MAV_RESULT_ACCEPTED
    lines = [s.text for s in rig.messages("STATUSTEXT") if s.text.startswith("sim:")]
    assert lines and any("truncated=1" in ln or "garbage_bytes=" in ln for ln in lines)


def test_gcs_heartbeat_loss_triggers_the_data_link_failsafe_when_enabled():
    rig = SimRig(params=ParamStore({"NAV_DLL_ACT": 3, "COM_DL_LOSS_T": 5.0}))  # land after 5 s
    rig.run(0.3)

    def gcs_heartbeat():
        rig.send(rig.mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0))

    rig.fly_offboard_to_altitude(1.5)  # (its stream sends no heartbeats: the link is "lost" already)
    texts = [s.text for s in rig.messages("STATUSTEXT")]
    assert not any("GCS" in t for t in texts)  # never heard a GCS: nothing to lose yet
    assert rig.command(176, 1 | 128, 4, 3).result == 0  # Hold
    rig.stream = gcs_heartbeat
    rig.run(2.0)
    rig.stream = None
    t_last = rig.t
    hb = rig.wait("HEARTBEAT", lambda h: h.custom_mode == LAND, timeout=7.0)
    assert hb is not None and 4.9 <= rig.t - t_last <= 5.6
    assert any("no connection to GCS" in s.text for s in rig.messages("STATUSTEXT"))


def test_hover_thrust_starts_at_the_vehicle_value_and_holds_altitude(rig: SimRig):
    rig.send(rig.mav.param_request_read_encode(1, 1, b"MPC_THR_HOVER", -1))
    hover = rig.wait("PARAM_VALUE", lambda p: p.param_id == "MPC_THR_HOVER").param_value
    assert hover == pytest.approx(rig.hover_thrust(), abs=0.01)
    assert rig.command(400, 1).result == 0
    assert rig.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 1.5).result == 0
    assert rig.wait("HEARTBEAT", lambda h: h.custom_mode == HOLD, timeout=10.0) is not None
    rig.run(5.0)
    zs = [msg.z for msg in rig.messages("LOCAL_POSITION_NED", since=rig.t - 3.0)]
    assert max(zs) - min(zs) < 0.1 and -sum(zs) / len(zs) == pytest.approx(1.5, abs=0.15)


def test_mocap_alpha_beta_estimator_tracks_velocity():
    """The fallback onboard estimate (for vehicles without their own): 50 Hz mocap positions of a
    vehicle moving at (1, −0.5, 0.2) m/s → that velocity, and the measured position."""
    from types import SimpleNamespace

    from plant_sim.telemetry import MocapEstimator

    est = MocapEstimator()
    for k in range(100):
        t = k * 0.02
        est.feed([SimpleNamespace(t=t, position_ned=(1.0 * t, -0.5 * t, 0.2 * t), q_wxyz=(1.0, 0.0, 0.0, 0.0))])
    e = est.estimate
    assert e.velocity_ned == pytest.approx((1.0, -0.5, 0.2), abs=1e-3)
    assert e.position_ned == pytest.approx((1.98, -0.99, 0.396))
    assert e.valid(2.0) and not e.valid(3.0)
    est.feed([SimpleNamespace(t=2.0, position_ned=(math.nan, 0.0, 0.0), q_wxyz=(1.0, 0.0, 0.0, 0.0))])
    assert est.estimate.samples == 100  # non-finite samples are skipped
