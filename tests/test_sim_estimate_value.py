"""The onboard estimate is an immutable value the runtime builds and hands to its consumers
(issue 15, typed boundaries): never shared and changed in place."""

from __future__ import annotations

import pytest

from plant_sim.link import LinkImpairment, MemoryPipe
from plant_sim.params import load_vehicle
from plant_sim.runtime import SimRuntime
from plant_sim.telemetry import LocalEstimate
from plant_sim.vehicle import SimVehicle


def test_estimate_is_immutable():
    est = LocalEstimate()
    with pytest.raises(AttributeError):
        est.t = 1.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        est.__dict__  # noqa: B018 - slotted: no instance dict
    assert not est.valid(0.0)


def test_runtime_hands_each_new_estimate_to_commander_and_endpoint():
    vehicle = SimVehicle(load_vehicle("mk_quad"), seed=2, battery_drain=False)
    vehicle.reset((0.0, 0.0, -1.0), hovering=True)
    _gcs, vehicle_end = MemoryPipe.pair(lambda: vehicle.t, LinkImpairment(), LinkImpairment())
    rt = SimRuntime.build(vehicle, {"api": vehicle_end})
    first = rt.estimate
    assert first.samples == 1 and first.valid(vehicle.t)
    seen = [first]
    t = 0.0
    for _ in range(10):
        t += 0.02
        rt.run_until(t)
        est = rt.estimate
        assert rt.commander.estimate is est and rt.endpoint.estimate is est
        seen.append(est)
    assert first == seen[0] and first.samples == 1          # the old value is unchanged
    assert [e.samples for e in seen] == sorted({e.samples for e in seen})  # a new value each refresh
    assert seen[-1].t == pytest.approx(vehicle.t) and seen[-1].refreshed_at == pytest.approx(vehicle.t)
    assert seen[-1].position_ned[2] == pytest.approx(-1.0, abs=0.05)
