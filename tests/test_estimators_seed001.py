"""Each estimator of seeds 000/001/002 on a double integrator in closed loop (gcs.trials.observers'
harness: PD hold + u_d = −d̂, the commanded force felt at once): a known constant and a known
sinusoid; the estimate converges and the error stays within a stated bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.trials.observers import Scenario, observer_set, run_observer

MASS, F_HZ = 1.5, 2.0
SET = observer_set(MASS, F_HZ, 0.9 * 1.0, 2 * math.pi * 1.0 / 1.8)
MODEL_BASED = ["ndo (= reso, DO)", "ftndo", "fxtndo", "eso2", "eso3", "ftsdo (seed 000)"]
ADAPTIVE = ["rbfnn", "fls"]


def _run(name, dist, seconds=12.0):
    sc = Scenario("t", "t", MASS, 0.02, seconds, dist, 1, 1.0, observers=SET)
    r = run_observer(sc, SET[name])
    return r["t"], r["err"][:, 0], r["x"][:, 0]


@pytest.mark.parametrize("name", MODEL_BASED)
def test_observer_converges_to_a_constant(name):
    t, err, _ = _run(name, lambda t: np.array([1.0, 0.0, 0.0]))
    assert abs(err[0]) == pytest.approx(1.0)            # starts at 0: the whole 1 N is the initial error
    assert np.max(np.abs(err[t > 6.0])) < 0.01, name      # converged (all: 2 Hz linear equivalent, 5 time constants)


@pytest.mark.parametrize("name", MODEL_BASED)
def test_observer_tracks_a_sinusoid_within_its_bandwidth(name):
    # 1 N at 0.2 Hz, a tenth of the observer frequency: each observer pole lags ≈ 0.1 rad, so the error
    # is ≈ 0.1 N rms per pole (the ESO3's triple pole: ≈ 0.21 N)
    t, err, _ = _run(name, lambda t: np.array([math.sin(2 * math.pi * 0.2 * t), 0.0, 0.0]))
    rms = math.sqrt(np.mean(err[t > 6.0] ** 2))
    assert rms < (0.25 if name == "eso3" else 0.15), f"{name}: rms {rms:.3f} N"


@pytest.mark.parametrize("name", ADAPTIVE)
def test_adaptive_estimators_take_up_a_constant_and_hold(name):
    # model-free: driven by the tracking surface; with σ-modification they take up most of the force
    t, err, x = _run(name, lambda t: np.array([1.0, 0.0, 0.0]), seconds=30.0)
    assert np.all(np.isfinite(err))
    assert np.max(np.abs(err[t > 20.0])) < 0.6, name
    assert np.max(np.abs(x[t > 20.0])) < 0.06, name       # the loop holds (PD alone: 1 N / (m ω²) = 0.017 m … stays bounded)


def test_fixed_time_observer_converges_from_large_errors_faster_than_linear():
    # the fixed-time NDO's α > 1 term: a 20 N initial error is removed faster than by the linear 2nd-order ESO
    def conv(name):
        t, err, _ = _run(name, lambda t: np.array([20.0, 0.0, 0.0]))
        idx = np.nonzero(np.abs(err) > 0.2)[0]
        return t[idx[-1]]
    assert conv("fxtndo") < conv("eso2")
