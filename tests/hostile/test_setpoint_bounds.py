"""Finding: absurd inputs (1e6 m, vz 3e38) drove the station's setpoints to 66° of tilt.

Whatever force a controller produces — huge, tiny, downward, NaN, inf, 3e38 — and whatever the
battery voltage and yaw, the setpoint the station sends stays within the tilt limit and the
normalized thrust within [thrust_min_norm, thrust_max_norm], and is a unit quaternion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.setpoint import SetpointBuilder
from gcs.control.thrust_model import make_thrust_model
from gcs.control.vehicle_model import load_vehicle_model

PARAMS = load_vehicle_model("mk_quad")


def _tilt(q) -> float:
    w, x, y, z = q
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


@pytest.mark.parametrize("max_tilt_deg", [20.0, 45.0])
def test_no_force_gives_a_setpoint_beyond_the_tilt_and_thrust_limits(max_tilt_deg):
    b = SetpointBuilder(PARAMS.mass_kg, make_thrust_model(PARAMS.mass_kg, PARAMS), max_tilt_deg=max_tilt_deg)
    rng = np.random.default_rng(13)
    specials = [0.0, -0.0, 1e-30, -1e-30, 1e6, -1e6, 3e38, -3e38, 1.7e308, -1.7e308, math.inf, -math.inf,
                math.nan]
    forces = [(a, b_, c) for a in specials[::3] for b_ in specials[1::3] for c in specials]
    forces += [tuple(v) for v in rng.normal(0.0, 1.0, (3000, 3)) * 10.0 ** rng.uniform(-3, 9, (3000, 1))]
    volts = [math.nan, 0.0, -5.0, 1e9, 14.8, 16.8, 10.0]
    yaws = [0.0, 3.0, -1e30, math.nan, math.inf]
    for i, f in enumerate(forces):
        sp = b.build(f, yaws[i % len(yaws)], volts[i % len(volts)])
        q = sp.q_wxyz
        assert all(math.isfinite(c) for c in q) and abs(sum(c * c for c in q) - 1.0) < 1e-6, (f, q)
        assert _tilt(q) <= math.radians(max_tilt_deg) + 1e-6, (f, math.degrees(_tilt(q)))
        assert b.thrust_min_norm <= sp.thrust_norm <= b.thrust_max_norm, (f, sp.thrust_norm)
        assert math.isfinite(sp.thrust_norm)
