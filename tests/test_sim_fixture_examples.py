"""The ``sim_vehicle`` pytest fixture (plant_sim.pytest_plugin, a ``pytest11`` entry point) as another
project would use it: two example tests, one flying with MAVSDK, one with pymavlink. Each gets its
own ``plant-sim serve`` on free ports; the fixture lands the vehicle and stops the process after."""

from __future__ import annotations

import asyncio
import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from tests.waiting import async_wait_until  # noqa: E402

pytestmark = pytest.mark.e2e

PX4_CUSTOM_MAIN_MODE_OFFBOARD = 6


def _altitude(sim) -> float:
    return -float(sim.truth()["position_ned"][2])


def climb_with_pymavlink(sim_vehicle, conn) -> callable:
    """Arm, OFFBOARD on attitude setpoints, climb above 0.3 m; returns the setpoint streamer."""
    try:
        assert conn.wait_heartbeat(timeout=10) is not None, "no heartbeat from the sim"
        conn.target_system, conn.target_component = 1, 1

        def stream(thrust: float, seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, thrust)
                conn.recv_match(blocking=False)
                time.sleep(0.02)

        stream(0.2, 0.5)                   # proof of life before OFFBOARD
        conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        sim_vehicle.wait_for(lambda s: s["armed"], 5)
        conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                                   mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_CUSTOM_MAIN_MODE_OFFBOARD,
                                   0, 0, 0, 0, 0)
        stream(0.2, 0.3)
        assert sim_vehicle.status()["mode"] == "OFFBOARD"
        stream(0.75, 1.5)                  # climb on thrust above hover
        assert _altitude(sim_vehicle) > 0.3
        return stream
    except BaseException:
        conn.close()
        raise


@pytest.mark.sim_vehicle(args=["--uplink-delay-ms=0"])
def test_pymavlink_client_flies_the_fixture(sim_vehicle):
    conn = mavutil.mavlink_connection(sim_vehicle.pymavlink_url, source_system=250, source_component=190,
                                      dialect="common")
    try:
        stream = climb_with_pymavlink(sim_vehicle, conn)
        # the side channel: a scripted disturbance shows in the truth
        sim_vehicle.disturbance(force_ned_N=(0.0, 1.5, 0.0))
        stream(0.6, 0.3)
        assert sim_vehicle.truth()["force_dist_ned_N"][1] == pytest.approx(1.5, abs=0.5)
        # left flying on purpose: the fixture's teardown lands it (AUTO.LAND) and stops the sim
    finally:
        conn.close()


@pytest.mark.sim_vehicle(args=["--uplink-delay-ms=0"])
def test_mavsdk_client_flies_the_fixture(sim_vehicle):
    pytest.importorskip("mavsdk")
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.plugins.offboard import Attitude

    async def fly() -> None:
        drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        await drone.add_any_connection(sim_vehicle.mavsdk_url)
        system = await drone.first_autopilot(15.0)
        assert system is not None, "MAVSDK found no autopilot"
        action, offboard = ActionAsync(system), OffboardAsync(system)
        await action.arm()
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.3))
        await offboard.start()
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.75))
        assert await async_wait_until(lambda: _altitude(sim_vehicle) > 0.3, 10.0, 0.1), _altitude(sim_vehicle)
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.6))
        # leave it armed and flying: the fixture lands it
    asyncio.run(fly())
    assert sim_vehicle.status()["armed"]


def test_teardown_lands_a_flying_vehicle_and_stops_the_sim():
    from plant_sim.pytest_plugin import start_sim_vehicle

    sim = start_sim_vehicle(args=["--uplink-delay-ms=0"])
    try:
        conn = mavutil.mavlink_connection(sim.pymavlink_url, source_system=250, source_component=190)
        climb_with_pymavlink(sim, conn)
        conn.close()
    finally:
        report = sim.land_and_stop(land_timeout_s=40)
    assert "error" not in report and report["final"]["armed"] is False and report["final"]["landed"], report
    assert not sim.process.running
