"""Take-off from the ground on the simulated PX4 alone (no MAVSDK): the offboard position take-off
MAVSDK's offboard_position_ned example does, PX4's take-off state machine and ramp
(mc_pos_control Takeoff.cpp) and the land detector's thrust criteria (MulticopterLandDetector.cpp).
In process on the simulated clock, through real MAVLink bytes decoded by pymavlink."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as m

from plant_sim.autopilot.takeoff import GRAVITY, TakeoffHandling, TakeoffState
from tests.test_sim_mavlink import SimRig

#: SET_POSITION_TARGET_LOCAL_NED type_mask of MAVSDK's set_position_ned: x, y, z and yaw only
POSITION_YAW = 8 | 16 | 32 | 64 | 128 | 256 | 2048


def _position_stream(rig: SimRig, north: float, east: float, down: float, yaw: float):
    def send() -> None:
        rig.send(rig.mav.set_position_target_local_ned_encode(
            int(rig.t * 1000), 1, 1, m.MAV_FRAME_LOCAL_NED, POSITION_YAW, north, east, down, 0, 0, 0, 0, 0, 0, yaw, 0))
    return send


@pytest.mark.parametrize("target", [(3.0, 2.0, -4.0, math.radians(90.0)), (0.0, 0.0, -4.0, 0.0)],
                         ids=["mavsdk_example_3_2_4_yaw90", "straight_up_4m"])
def test_offboard_position_takeoff_from_the_ground_reaches_the_setpoint(target):
    """MAVSDK's sequence: arm, one setpoint at the vehicle (0, 0, 0), OFFBOARD, then a setpoint 4 m up.
    PX4 spools up (COM_SPOOLUP_TIME 1 s), ramps the climb-speed limit over MPC_TKO_RAMP_T (3 s) and
    flies there. Before the fix the vehicle hopped: every lift-off with the full tilt asked at once cut
    the collective in the mixer, it fell back, and the land detector (ground contact only, thrust
    ignored) declared it landed again — 'Landing detected' over and over, never above 5 cm."""
    rig = SimRig()
    rig.run(0.5)
    assert rig.command(400, 1).result == 0
    rig.run(0.3)
    rig.stream = _position_stream(rig, 0.0, 0.0, 0.0, 0.0)
    rig.run(0.1)
    assert rig.command(176, 1 | 128, 6, 0).result == 0
    mark = len(rig.log)
    rig.stream = _position_stream(rig, *target)
    t0 = rig.t
    reached_after = None
    lifted = False
    touched_again = False
    while rig.t < t0 + 8.0:
        rig.tick()
        z = rig.vehicle.state.position_ned[2]
        lifted = lifted or z < -0.1
        touched_again = touched_again or (lifted and z > -0.05)
        if reached_after is None and math.dist(rig.vehicle.state.position_ned, target[:3]) < 0.3:
            reached_after = rig.t - t0
    texts = [msg.text for _, msg in rig.log[mark:] if msg.get_type() == "STATUSTEXT"]
    assert "Landing detected" not in texts, texts
    assert lifted and not touched_again, "the vehicle came back down during the take-off"
    # within 0.3 m of the setpoint in 8 s (measured: 5.4 s for both targets)
    assert reached_after is not None and reached_after < 8.0, rig.vehicle.state.position_ned
    states = [msg.landed_state for _, msg in rig.log[mark:] if msg.get_type() == "EXTENDED_SYS_STATE"]
    first_in_air = states.index(m.MAV_LANDED_STATE_IN_AIR)
    assert m.MAV_LANDED_STATE_ON_GROUND not in states[first_in_air:], states
    assert rig.rt.commander.takeoff.state is TakeoffState.FLIGHT


def test_takeoff_state_machine_and_ramp_follow_px4():
    """Takeoff.cpp: spool-up time after arming, RAMPUP only when asked, the ramp from −g/P to the
    climb speed over the ramp time, FLIGHT back to READY_FOR_TAKEOFF when landed."""
    tk = TakeoffHandling(spoolup_time_s=1.0, ramp_time_s=3.0, z_vel_p_acc=4.0)
    assert tk.update_state(False, True, True, 0.0) is TakeoffState.DISARMED
    assert tk.update_state(True, True, True, 10.0) is TakeoffState.SPOOLUP
    assert tk.update_ramp(0.01, 3.0) == pytest.approx(-GRAVITY / 4.0)  # zero thrust from the velocity loop
    assert tk.update_state(True, True, False, 11.0) is TakeoffState.READY_FOR_TAKEOFF  # spooled up, not asked
    assert tk.update_state(True, True, True, 11.01) is TakeoffState.RAMPUP
    limits = [tk.update_ramp(0.01, 3.0) for _ in range(150)]
    assert limits[0] == pytest.approx(-GRAVITY / 4.0 + 0.01 / 3.0 * (3.0 + GRAVITY / 4.0))
    assert limits[-1] == pytest.approx(-GRAVITY / 4.0 + 0.5 * (3.0 + GRAVITY / 4.0), abs=1e-6)  # halfway
    assert all(b > a for a, b in zip(limits, limits[1:]))
    # landed does not end a ramp; the ramp's end does
    assert tk.update_state(True, True, True, 12.5) is TakeoffState.RAMPUP
    for _ in range(151):
        tk.update_ramp(0.01, 3.0)
    assert tk.update_state(True, False, True, 14.1) is TakeoffState.FLIGHT
    assert tk.update_ramp(0.01, 3.0) == 3.0
    assert tk.update_state(True, True, False, 20.0) is TakeoffState.READY_FOR_TAKEOFF
    assert tk.update_state(False, True, False, 21.0) is TakeoffState.DISARMED


def test_land_detector_needs_low_thrust_as_px4():
    """MulticopterLandDetector.cpp: on the ground but with the thrust above the minimum the vehicle is
    not landed (landed ends at once when the thrust rises); landed again only with minimum thrust."""
    rig = SimRig()
    rig.run(0.5)
    hover = rig.hover_thrust()
    rig.stream_attitude(0.05)
    rig.run(0.3)
    assert rig.command(400, 1).result == 0
    assert rig.command(176, 1 | 128, 6, 0).result == 0  # OFFBOARD attitude: no climb-rate control
    commander = rig.rt.commander
    rig.run(1.0)
    assert commander.landed
    mark = len(rig.log)
    rig.stream_attitude(0.8 * hover)  # still on the ground: not enough to lift
    rig.run(2.0)
    assert rig.vehicle.state.landed and not commander.landed
    rig.stream_attitude(0.05)  # idle: below MPC_MANTHR_MIN + 0.01
    rig.run(1.0)
    assert commander.landed
    texts = [msg.text for _, msg in rig.log[mark:] if msg.get_type() == "STATUSTEXT"]
    assert texts.count("Landing detected") == 1, texts
