"""MRAC / I-MRAC / PI + Adaptive (seed 003 eq. 17–22): Lyapunov P, modification sign, projection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.base import Reference
from gcs.control.plant import DelayedLagPlant
from gcs.control.registry import make_controller

MASS = 1.5
DT = 0.02
HOLD = (0.0, 0.0, -1.0)


@pytest.mark.parametrize("name", ["mrac", "imrac", "pi_adaptive"])
def test_lyapunov_matrix_and_modification_constant(name):
    c = make_controller(name, MASS)
    est = c.estimator
    P, A_m = est.P, est.A_m
    assert np.allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    assert np.allclose(P @ A_m + A_m.T @ P, -np.eye(A_m.shape[0]) * est.q_scale, atol=1e-9)
    assert est.c_mod > 0  # −Bᵀ P A_m⁻¹ B > 0, so the ν term damps
    assert est.order == (2 if name == "mrac" else 3)
    assert est.gamma == 50.0 and est.nu == 0.1


def _fly_with(controller, disturbance, seconds, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    plant = DelayedLagPlant(MASS, delay_s=0.04, lag_s=0.1, dt=DT, disturbance=disturbance, position_ned=HOLD)
    ref = Reference(HOLD)
    meas = plant.measure()
    controller.reset(meas)
    history = []
    for _ in range(int(round(seconds / DT))):
        if noise:
            from gcs.control.base import Measurement
            p = tuple(meas.position_ned[i] + noise * rng.standard_normal() for i in range(3))
            v = tuple(meas.velocity_ned[i] + 10 * noise * rng.standard_normal() for i in range(3))
            meas = Measurement(meas.t, p, v)
        out = controller.update(meas, ref, DT)
        history.append(controller.estimator.parameters())
        meas = plant.step(out.force_ned)
    return history, meas


@pytest.mark.parametrize("name", ["mrac", "imrac"])
def test_parameters_stay_inside_projection_bounds(name):
    # small bounds and a disturbance far larger than they allow, with noisy measurements:
    # the unprojected law would push the parameters well past the bounds
    bounds = {"linear": 0.2, "quadratic": 0.1, "constant": 1.0, "thrust": 0.5}
    c = make_controller(name, MASS, overrides={"estimator": {"theta_max": bounds, "gamma": 500.0}})

    def push(t):
        return (3.0 * math.sin(0.5 * t), 6.0 if t > 2 else 0.0, 2.0)

    history, _ = _fly_with(c, push, 20.0, noise=0.002)
    terms = c.estimator.regressor
    limit = [bounds[t] for t in terms]
    worst = [max(abs(h[axis][k]) for h in history for axis in range(3)) for k in range(len(terms))]
    for k, term in enumerate(terms):
        assert worst[k] <= limit[k] + 1e-12, f"{term}: {worst[k]} > {limit[k]}"
    # the constant term really is driven to its bound (the test can fail)
    k_const = terms.index("constant")
    assert worst[k_const] > 0.9 * limit[k_const]


def test_pi_adaptive_uses_no_state_dependent_terms():
    c = make_controller("pi_adaptive", MASS)
    assert c.estimator.regressor == ("constant", "thrust")


def test_imrac_adapts_to_a_constant_push():
    c = make_controller("imrac", MASS)
    history, meas = _fly_with(c, lambda t: (0.0, 2.0 if t >= 1 else 0.0, 0.0), 30.0)
    k_const = c.estimator.regressor.index("constant")
    assert history[-1][1][k_const] > 0.5          # the adaptive constant takes part of the push
    assert abs(meas.position_ned[1]) < 0.01


def test_thrust_term_adapts_on_the_vertical_only():
    c = make_controller("mrac", MASS)
    _fly_with(c, lambda t: (0.0, 2.0, 1.0), 10.0)
    k = c.estimator.regressor.index("thrust")
    theta = c.estimator.parameters()
    assert theta[0][k] == 0.0 and theta[1][k] == 0.0
    assert theta[2][k] != 0.0


@pytest.mark.parametrize("name", ["mrac", "imrac", "pi_adaptive"])
def test_thrust_term_does_not_double_the_vertical_adaptation_gain(name):
    """In hover the thrust regressor must not be collinear with the constant one: with Φ_T = u_T/(m g)
    ≈ −1 both adapted the same direction and the vertical F̂ moved at 2γ (MRAC's vertical limit cycle
    in still air). For the same position error, the vertical and horizontal estimates move alike."""
    from gcs.control.base import Measurement
    c = make_controller(name, MASS)
    c.reset(Measurement(0.0, HOLD, (0.0, 0.0, 0.0)))
    ref = Reference(HOLD)
    c.update(Measurement(0.0, HOLD, (0.0, 0.0, 0.0)), ref, DT)        # start: e = 0
    off = (HOLD[0], HOLD[1] + 0.05, HOLD[2] + 0.05)
    c.update(Measurement(DT, off, (0.0, 0.0, 0.0)), ref, DT)
    c.update(Measurement(2 * DT, off, (0.0, 0.0, 0.0)), ref, DT)
    f = c.estimator.estimate
    assert f[1] != 0.0
    assert f[2] == pytest.approx(f[1], rel=0.05)


def test_mrac_vertical_does_not_limit_cycle_in_still_air():
    c = make_controller("mrac", MASS)
    plant = DelayedLagPlant(MASS, delay_s=0.06, lag_s=0.1, dt=DT, disturbance=lambda t: (0.0, 0.0, 0.0),
                            position_ned=(0.0, 0.0, -0.95))
    ref = Reference(HOLD)
    meas = plant.measure()
    c.reset(meas)
    z = []
    for k in range(int(40.0 / DT)):
        meas = plant.step(c.update(meas, ref, DT).force_ned)
        if k * DT > 25.0:
            z.append(meas.position_ned[2] - HOLD[2])
    assert max(abs(e) for e in z) < 0.002
