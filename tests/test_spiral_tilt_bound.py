"""bench/spiral_tilt_bound.py: what a 15° inclination limit leaves on seed 002's spiral (issue 11).

The fly-away of ``ppaisc`` on ``spiral_quad2kg_18in`` is the law's only if the vehicle can do better within
the same limit. These pin the bench's answers: the spiral's entry (the reference steps to 3 m/s while eq. 71
switches on) can be caught up in under a second, and a causal receding-horizon plan (reference known
ahead, disturbance frozen at its present value) stays far inside the 6 m fly-away threshold.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "spiral_tilt_bound.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("spiral_tilt_bound", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["spiral_tilt_bound"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def spiral(bench):
    from gcs.control.base import GRAVITY
    from gcs.trials.ideal_plant import load_ideal_trial

    trial = load_ideal_trial(bench.TRIAL)
    t = np.arange(0.0, trial.duration + 1e-9, 0.1)
    ref = np.array([trial.ref_at(x)[0][:2] for x in t])
    force = np.array([trial.disturbance_at(x)[0] for x in t])
    lim = math.tan(math.radians(15.0)) * (trial.mass * GRAVITY + force[:, 2])   # N of horizontal thrust
    return trial, t, ref, force, lim


def test_the_entry_step_can_be_caught_up_within_the_limit(bench, spiral):
    trial, t, ref, force, lim = spiral
    v0 = np.asarray(trial.ref_at(0.0)[1][:2], float)
    a0 = np.asarray(trial.ref_at(0.0)[2][:2], float)
    left, t_catch, lag = bench.entry(v0, a0, force[0, :2], trial.mass, float(lim[0]))
    # eq. 71 at t = 0 is (4, 5.5, 7) N: 6.80 N of horizontal force against 7.13 N at 15° (m g + 7 N vertical)
    assert left == pytest.approx(0.33, abs=0.01)
    # but its push along the path (+x) helps: the 3 m/s step is caught up in < 1 s while following the turn
    assert t_catch == pytest.approx(0.93, abs=0.01)
    assert lag == pytest.approx(1.40, abs=0.01)


def test_a_causal_plan_within_15_degrees_stays_far_below_the_flyaway_threshold(bench, spiral):
    trial, t, ref, force, lim = spiral
    worst = bench.receding_horizon(t, ref, force, trial.mass, lim, 4.0, 1.0)
    bound = bench.min_worst_error(t, ref, force, trial.mass, lim, (0.0, 0.0))
    assert bound == pytest.approx(1.29, abs=0.01)         # full preview, from rest
    assert bound <= worst < 3.0                           # causal: measured 2.18 m; fly-away threshold 6 m
