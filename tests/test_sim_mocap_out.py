"""The runtime's mocap output (the hook a direct-mocap ground station, e.g. NatNet, uses) and the
current-time estimate on the telemetry path (issue 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m

from plant_sim.link import LinkImpairment, MemoryPipe
from plant_sim.params import load_vehicle
from plant_sim.runtime import SimRuntime
from plant_sim.vehicle import SimVehicle

MK = load_vehicle("mk_quad")


def _rig(seed: int = 3):
    vehicle = SimVehicle(MK, seed=seed, battery_drain=False)
    vehicle.reset((0.0, 0.0, -1.0), hovering=True)
    gcs, vehicle_end = MemoryPipe.pair(lambda: vehicle.t, LinkImpairment(), LinkImpairment())
    rt = SimRuntime.build(vehicle, {"api": vehicle_end})
    return vehicle, gcs, rt


def test_mocap_listener_gets_every_sample_once_at_its_availability_time():
    vehicle, gcs, rt = _rig()
    got: list[tuple[float, object]] = []
    rt.add_mocap_listener(lambda samples: got.extend((rt.t, s) for s in samples))
    t = 0.0
    while t < 3.0 - 1e-9:          # a 50 Hz lock-step caller, as the fast trial runner
        t += 0.02
        rt.run_until(t)
    times = np.array([s.t for _, s in got])
    phase, eps = vehicle.mocap_clock
    assert np.allclose(np.diff(times), 0.02 / (1.0 + eps), atol=1e-9)        # every frame, in order, once
    assert times[-1] > 3.0 - 0.02 - MK.mocap.latency_s - 1e-9
    for at, s in got:
        assert s.t_available == pytest.approx(s.t + MK.mocap.latency_s)
        # delivered at the first physics step at or after its availability (1 ms grid)
        assert s.t_available - 1e-9 <= at < s.t_available + vehicle.h + 1e-9
        assert s.position_ned.shape == (3,) and abs(np.linalg.norm(s.q_wxyz) - 1.0) < 1e-12
        assert abs(s.position_ned[2] + 1.0) < 0.05


def test_without_listener_no_extra_service_points():
    """Lock-step cost: the mocap availability instants are serviced only when someone listens."""
    counts = []
    for listen in (False, True):
        _, _, rt = _rig()
        if listen:
            rt.add_mocap_listener(lambda samples: None)
        t = 0.0
        while t < 2.0 - 1e-9:
            t += 0.02
            rt.run_until(t)
        counts.append(rt.service_points)
    assert counts[1] > counts[0] + 90          # ≈ one extra per mocap frame


def test_local_position_ned_carries_the_estimate_of_its_send_time():
    """LOCAL_POSITION_NED = truth at its time_boot_ms plus the EKF2 model's mm-level error, whatever
    the phase of the mocap clock against the 50 Hz stream (the old one sent a 20 ms old pose)."""
    for seed in (1, 2, 3):
        vehicle, gcs, rt = _rig(seed)
        mav = m.MAVLink(None, srcSystem=245, srcComponent=190)
        mav.robust_parsing = True
        truth_at: dict[int, tuple] = {}
        errs = []
        t = 0.0
        while t < 4.0 - 1e-9:
            t += 0.02
            rt.run_until(t)
            truth_at[int(round(vehicle.t * 1000))] = (vehicle.state.position_ned.copy(),
                                                     vehicle.state.velocity_ned.copy())
            for data in gcs.recv():
                for msg in mav.parse_buffer(data) or []:
                    if msg.get_type() == "LOCAL_POSITION_NED" and msg.time_boot_ms in truth_at:
                        p, v = truth_at[msg.time_boot_ms]
                        errs.append((msg.x - p[0], msg.y - p[1], msg.z - p[2],
                                     msg.vx - v[0], msg.vy - v[1], msg.vz - v[2]))
        errs = np.array(errs)
        assert len(errs) > 150
        assert np.all(np.abs(errs[:, :3]) < 0.01) and np.all(np.abs(errs[:, 3:]) < 0.02)
        assert rt.estimate.t == pytest.approx(vehicle.t) and not math.isinf(rt.estimate.refreshed_at)
