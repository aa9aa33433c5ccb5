"""Every registered controller holds a hover against a step force on the rig-like plant.

Plant (gcs.control.plant.DelayedLagPlant): m p̈ = F + m G + F_d, F = the commanded u_T after a
40 ms delay and a 0.1 s first-order lag, 50 Hz control, mass 1.5 kg (seed 003's rig). A 2 N step
along +y and 1 N along +x arrive at t = 5 s; the controllers must stay within the stated bounds
and remove (or nearly remove) the offset by the end.
"""

from __future__ import annotations

import math

import pytest

from gcs.control.base import GRAVITY, ControlOutput, Measurement, Reference
from gcs.control.plant import DelayedLagPlant
from gcs.control.registry import CONTROLLER_NAMES, make_controller

MASS = 1.5
DT = 0.02
HOLD = (0.0, 0.0, -1.0)

# max |error| after the step (m) and |final error| (m) per controller, from the step physics:
# the dead time alone lets a 2 N push move the vehicle several cm before anything can react.
BOUNDS = {
    "pi": (0.15, 0.005), "pi_tr2": (0.10, 0.005), "pi_do": (0.10, 0.005), "pi_eso": (0.12, 0.005),
    "adrc": (0.12, 0.005), "mrac": (0.30, 0.10), "imrac": (0.15, 0.01), "pi_adaptive": (0.15, 0.01),
    "px4_cascade": (0.80, 0.05), "pi_ndo": (0.10, 0.005), "pi_ftsdo": (0.10, 0.005),
    # beyond the paper (issue 10); the INDI's P-D outer loop (tr95 = 3 s reference model) is softer
    "pi_pred_do": (0.10, 0.005), "l1_ac": (0.10, 0.005), "indi": (0.15, 0.005), "best_pred": (0.08, 0.005),
}


def step_force(t):
    return (1.0, 2.0, 0.0) if t >= 5.0 else (0.0, 0.0, 0.0)


def fly(controller, seconds=30.0, disturbance=step_force, plant=None):
    plant = plant or DelayedLagPlant(MASS, delay_s=0.04, lag_s=0.1, dt=DT, disturbance=disturbance,
                                     position_ned=HOLD)
    ref = Reference(HOLD)
    meas = plant.measure()
    controller.reset(meas)
    worst = 0.0
    out = None
    for _ in range(int(round(seconds / DT))):
        out = controller.update(meas, ref, DT)
        assert all(math.isfinite(c) for c in out.force_ned)
        meas = plant.step(out.force_ned)
        err = max(abs(meas.position_ned[i] - HOLD[i]) for i in range(3))
        if meas.t > 5.0:
            worst = max(worst, err)
    final = max(abs(meas.position_ned[i] - HOLD[i]) for i in range(3))
    return worst, final, out


@pytest.mark.parametrize("name", [n for n in CONTROLLER_NAMES if n != "px4_onboard"])
def test_controller_holds_hover_against_step_force(name):
    assert name in BOUNDS, f"add a stated bound for {name}"
    controller = make_controller(name, MASS)
    assert controller.kind == "attitude"
    worst, final, out = fly(controller)
    max_bound, final_bound = BOUNDS[name]
    assert worst < max_bound, f"{name}: max error {worst:.3f} m"
    assert final < final_bound, f"{name}: final error {final:.4f} m"
    assert worst > 0.005  # the push is felt: the test plant really disturbs the vehicle


def test_disturbance_estimate_matches_the_push():
    for name in ("pi_do", "pi_eso", "adrc", "px4_cascade"):
        _, _, out = fly(make_controller(name, MASS))
        assert out.disturbance_force_ned == pytest.approx((1.0, 2.0, 0.0), abs=0.05), name
        if name != "px4_cascade":
            assert out.u_d == pytest.approx((-1.0, -2.0, 0.0), abs=0.05)


def test_px4_onboard_is_a_position_setpoint_controller():
    c = make_controller("px4_onboard", MASS)
    assert c.kind == "onboard_position"
    meas = Measurement(0.0, HOLD, (0.0, 0.0, 0.0))
    out = c.update(meas, Reference(HOLD, yaw=0.3), DT)
    assert out.force_ned == pytest.approx((0.0, 0.0, -MASS * GRAVITY))
    assert c.onboard_setpoint(Reference(HOLD, yaw=0.3))["position_ned"] == HOLD


@pytest.mark.parametrize("name", ["pi", "pi_do", "pi_eso", "adrc", "mrac", "imrac", "px4_cascade"])
def test_reset_with_previous_output_is_bumpless(name):
    c = make_controller(name, MASS)
    meas = Measurement(3.0, (0.02, -0.01, -1.03), (0.1, 0.0, -0.05))
    previous = ControlOutput((0.7, -1.9, -15.2), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    c.reset(meas, previous_output=previous)
    out = c.update(meas, Reference(HOLD), DT)
    # (PX4's D term on the differentiated velocity moves a little on the first real step)
    assert out.force_ned == pytest.approx(previous.force_ned, abs=0.01 if name == "px4_cascade" else 1e-6)


def test_switching_controller_in_flight_is_bumpless_and_keeps_holding():
    plant = DelayedLagPlant(MASS, delay_s=0.04, lag_s=0.1, dt=DT, disturbance=step_force, position_ned=HOLD)
    ref = Reference(HOLD)
    first = make_controller("pi", MASS)
    meas = plant.measure()
    first.reset(meas)
    for _ in range(500):  # 10 s, the push arrived at 5 s
        out = first.update(meas, ref, DT)
        meas = plant.step(out.force_ned)
    second = make_controller("pi_eso", MASS)
    second.reset(meas, previous_output=out)
    new = second.update(meas, ref, DT)
    assert new.force_ned == pytest.approx(out.force_ned, abs=0.3)
    for _ in range(500):
        new = second.update(meas, ref, DT)
        meas = plant.step(new.force_ned)
    assert max(abs(meas.position_ned[i] - HOLD[i]) for i in range(3)) < 0.005


@pytest.mark.parametrize("name", ["pi", "pi_do", "pi_eso", "adrc", "imrac", "px4_cascade"])
def test_freeze_holds_integrators_and_observers(name):
    c = make_controller(name, MASS)
    plant = DelayedLagPlant(MASS, delay_s=0.04, lag_s=0.1, dt=DT, disturbance=step_force, position_ned=HOLD)
    ref = Reference(HOLD)
    meas = plant.measure()
    c.reset(meas)
    for _ in range(400):  # 8 s: the push has been estimated / integrated
        out = c.update(meas, ref, DT)
        meas = plant.step(out.force_ned)
    c.freeze(True)
    frozen_meas = meas
    state_before = _integrator_state(c)
    outputs = [c.update(frozen_meas, ref, DT) for _ in range(100)]  # stale telemetry for 2 s
    assert _integrator_state(c) == state_before
    if name != "px4_cascade":  # (PX4's D-term filter still moves on stale data; its integrator does not)
        assert all(o.force_ned == pytest.approx(outputs[0].force_ned, abs=1e-9) for o in outputs)
    c.freeze(False)
    for _ in range(500):
        out = c.update(meas, ref, DT)
        meas = plant.step(out.force_ned)
    bound = 0.1 if name == "px4_cascade" else 0.02  # PX4's slow velocity integrator (I = 0.4)
    assert max(abs(meas.position_ned[i] - HOLD[i]) for i in range(3)) < bound


def _integrator_state(c):
    if hasattr(c, "pc"):
        return c.pc.velocity_integral
    return tuple(getattr(c.feedback, "s", ())), c.estimator.estimate


def test_non_finite_measurement_holds_the_last_output():
    c = make_controller("pi_eso", MASS)
    meas = Measurement(0.0, HOLD, (0.0, 0.0, 0.0))
    c.reset(meas)
    good = c.update(meas, Reference(HOLD), DT)
    bad = c.update(Measurement(0.02, (math.nan, 0.0, -1.0), (0.0, 0.0, 0.0)), Reference(HOLD), DT)
    assert not bad.valid and bad.force_ned == good.force_ned
    again = c.update(Measurement(0.04, HOLD, (0.0, 0.0, 0.0)), Reference(HOLD), DT)
    assert again.valid and all(math.isfinite(x) for x in again.force_ned)


def test_output_is_limited_in_tilt_and_thrust():
    c = make_controller("pi", MASS)
    meas = Measurement(0.0, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0))
    c.reset(meas)
    out = c.update(meas, Reference((50.0, 0.0, -1.0)), DT)  # 50 m step: huge horizontal demand
    fx, fy, fz = out.force_ned
    assert out.saturated
    assert math.degrees(math.atan2(math.hypot(fx, fy), -fz)) <= 45.0 + 1e-9
    assert math.sqrt(fx * fx + fy * fy + fz * fz) <= 1.8 * MASS * GRAVITY + 1e-9
    assert -fz >= 0.1 * MASS * GRAVITY - 1e-9


def _min_jerk(t: float, height: float = 1.0, duration: float = 3.0):
    """Minimum-jerk climb to ``height`` m in ``duration`` s: (z, vz, az) in NED."""
    s = min(max(t / duration, 0.0), 1.0)
    z = -height * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    vz = -height * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration if 0 < s < 1 else 0.0
    az = -height * (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2 if 0 < s < 1 else 0.0
    return z, vz, az


@pytest.mark.parametrize("name", ["pi", "pi_eso", "adrc", "imrac", "px4_cascade"])
def test_smooth_climb_with_feed_forward_is_followed_without_overshoot(name):
    # a take-off-like minimum-jerk climb given with its velocity and acceleration: the feed-forward
    # must not be counted twice (e.g. by the ADRC tracking differentiator) — no overshoot at the top
    c = make_controller(name, MASS)
    plant = DelayedLagPlant(MASS, delay_s=0.04, lag_s=0.1, dt=DT, position_ned=(0.0, 0.0, 0.0))
    meas = plant.measure()
    c.reset(meas)
    highest = 0.0
    worst_lag = 0.0
    for k in range(int(12.0 / DT)):
        z, vz, az = _min_jerk(k * DT)
        out = c.update(meas, Reference((0.0, 0.0, z), (0.0, 0.0, vz), (0.0, 0.0, az)), DT)
        meas = plant.step(out.force_ned)
        highest = max(highest, -meas.position_ned[2])
        worst_lag = max(worst_lag, abs(meas.position_ned[2] - _min_jerk(meas.t)[0]))
    assert abs(meas.position_ned[2] + 1.0) < 0.01
    assert highest < 1.0 + 0.03, f"{name} overshoots to {highest:.3f} m"
    assert worst_lag < 0.2, f"{name} lags the climb by {worst_lag:.3f} m"


@pytest.mark.parametrize("name", ["pi", "adrc", "mrac", "px4_cascade"])
def test_nan_feed_forward_means_not_given(name):
    c = make_controller(name, MASS)
    meas = Measurement(0.0, HOLD, (0.0, 0.0, 0.0))
    c.reset(meas)
    nan3 = (math.nan, math.nan, math.nan)
    out = c.update(meas, Reference(HOLD, nan3, nan3), DT)
    assert out.valid and out.force_ned == pytest.approx((0.0, 0.0, -MASS * GRAVITY), abs=1e-6)
