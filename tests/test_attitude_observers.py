"""The onboard torque observers (plant_sim/autopilot/attitude_eso.py ATTITUDE_OBSERVERS): each,
selected by name, estimates a constant body torque and the autopilot rejects it (the vehicle stays
level), as the seed 003 Table V ESO does; attitude_eso = True keeps meaning the ESO."""

from __future__ import annotations

import numpy as np
import pytest

from plant_sim.autopilot.attitude_eso import ATTITUDE_OBSERVERS
from plant_sim.params import load_vehicle
from plant_sim.vehicle import SimVehicle

TORQUE = (0.05, -0.03, 0.01)   # N·m, body FRD


def _hover_with_torque(**kw):
    v = SimVehicle(load_vehicle("mk_quad"), battery_drain=False, **kw)
    v.reset(position_ned=(0.0, 0.0, -1.0), hovering=True)
    thr = v.hover_thrust_norm()
    v.set_external_disturbance((0.0, 0.0, 0.0), TORQUE)
    for _ in range(150):
        v.set_attitude_target((1.0, 0.0, 0.0, 0.0), thr)
        v.advance(0.02)
    return v


@pytest.mark.parametrize("name", ["eso", "ndo", "ftndo", "fxtndo", "ftsdo"])
def test_named_observer_estimates_and_rejects_a_constant_torque(name):
    v = _hover_with_torque(attitude_observer=name)
    assert v.attitude_observer == name and v.attitude_eso
    est = v.eso_torque_estimate_frd_Nm
    assert est == pytest.approx(TORQUE, abs=2e-3), name
    assert np.max(np.abs(v.state.omega_frd)) < 5e-3


def test_attitude_eso_flag_is_the_eso_and_the_switch_is_live():
    v = SimVehicle(load_vehicle("mk_quad"), attitude_eso=True)
    assert v.attitude_observer == "eso"
    v.attitude_observer = "ftsdo"
    assert v.attitude_eso and v.attitude_observer == "ftsdo"
    v.attitude_eso = False
    assert v.attitude_observer == "none" and v.eso_torque_estimate_frd_Nm is None
    with pytest.raises(ValueError, match="unknown attitude observer"):
        v.attitude_observer = "kalman"
    assert set(ATTITUDE_OBSERVERS) >= {"none", "eso", "ndo", "reso", "ftndo", "fxtndo", "ftsdo"}


def test_vehicle_file_names_the_default_observer(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text('base = "mk_quad"\n[autopilot]\nattitude_observer = "fxtndo"\n')
    params = load_vehicle(str(f))
    assert params.gains.attitude_observer == "fxtndo"
    assert SimVehicle(params).attitude_observer == "fxtndo"
    assert SimVehicle(params, attitude_observer="none").attitude_observer == "none"
