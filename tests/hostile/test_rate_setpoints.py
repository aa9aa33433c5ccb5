"""Finding: body rates of 1e30 in one SET_ATTITUDE_TARGET tipped the vehicle to 62° and onto the ground.

The sim's rate setpoint is limited at MC_*RATE_MAX (PX4's attitude controller limit; offboard rates
are clamped at the same limit, see plant_sim.autopilot.rate_control.limit_rate_setpoint): a
1e30 rad/s feed-forward with a level attitude, or a 1e30 rate-only setpoint, for one 20 ms
setpoint followed by level again, leaves the vehicle within 0.3 m and a few degrees of where it was.
A separate attacker process sends the frame over UDP to `plant-sim serve` in the e2e variant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sim.autopilot.rate_control import RATE_MAX_CEILING, limit_rate_setpoint
from plant_sim.params import load_vehicle
from plant_sim.vehicle import SimVehicle

MK = load_vehicle("mk_quad")


def _tilt_deg(q) -> float:
    w, x, y, z = q
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def test_limit_rate_setpoint_clamps_per_axis_and_caps_the_limit():
    lim = np.array([3.8, 3.8, 3.5])
    assert limit_rate_setpoint(1e30, -1e30, 1.0, lim) == (3.8, -3.8, 1.0)
    assert limit_rate_setpoint(math.nan, 0.5, -0.5, lim) == (0.0, 0.5, -0.5)
    huge = np.array([1e30, 1e30, 1e30])
    assert limit_rate_setpoint(1e30, 0.0, 0.0, huge)[0] == pytest.approx(RATE_MAX_CEILING)


def _fly(kind):
    """3.5 s open-loop hover at a level attitude; ``kind`` puts one absurd setpoint at 0.5 s."""
    v = SimVehicle(MK, battery_drain=False, seed=3)
    v.reset((0.0, 0.0, -5.0), hovering=True)
    h = v.hover_thrust_norm()
    level = (1.0, 0.0, 0.0, 0.0)
    v.advance(0.5)
    if kind == "attitude_ff":
        assert v.set_attitude_target(level, h, body_rates_frd=(1e30, -1e30, 1e30))
    elif kind == "rates_only":
        assert v.set_rate_target((1e30, -1e30, 1e30), h)
    max_tilt = 0.0
    for _ in range(20):            # one setpoint period (20 ms) of it
        v.advance(0.001)
        max_tilt = max(max_tilt, _tilt_deg(v.state.q_wxyz))
    v.set_attitude_target(level, h)
    for _ in range(3000):
        v.advance(0.001)
        max_tilt = max(max_tilt, _tilt_deg(v.state.q_wxyz))
    return v.state, max_tilt


@pytest.mark.parametrize("kind", ["attitude_ff", "rates_only"])
def test_one_absurd_rate_setpoint_does_not_tip_the_vehicle(kind):
    clean, _ = _fly(None)          # the same open-loop hover without the attack (it drifts a little)
    s, max_tilt = _fly(kind)
    assert max_tilt < 10.0, max_tilt
    # open loop (no position controller here): the attack may leave a small velocity error (the
    # mixer's desaturation while the yaw axis saturates) that a station would correct; it must be
    # small, and nothing sideways
    assert float(np.linalg.norm(s.velocity_ned - clean.velocity_ned)) < 0.3
    assert float(np.linalg.norm(s.position_ned[:2] - clean.position_ned[:2])) < 0.1
    assert not s.landed and np.all(np.isfinite(s.omega_frd))
