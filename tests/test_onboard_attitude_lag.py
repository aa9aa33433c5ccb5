"""The onboard attitude halves of seeds 002 / 004 (plant_sim.autopilot.custom_attitude) through the ESC lag
of the paper's rig vehicle mk_quad (τ_esc = 0.1 s): the measured cause (the printed laws' phase margin
through the lag), the compensation rule, and the sim alone flying a 10° roll step and a hover with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sim.autopilot.custom_attitude import (dsc_linearization, lag_compensation_gain, loop_margins,
                                                 make_custom_attitude, tilt_prioritized_target, tsmc_linearization,
                                                 with_attitude_controller)
from plant_sim.params import load_vehicle
from plant_sim.vehicle import SimVehicle

PERIOD_S = 1.0 / 250.0            # the onboard laws' period (attitude_controller_hz)
MK_TAU_S = 0.1                    # mk_quad's ESC lag (seed 003)


def test_the_printed_laws_lose_their_phase_margin_through_mk_quads_esc_lag():
    """The cause, linearized: as printed (ideal actuator) both laws have ≥ 65° of phase margin; through a
    0.1 s first-order lag the DSC half keeps 11° and the TSMC half at the paper trial's 20 1/s none. The
    old TSMC rule (rate 1/(4 τ_esc) = 2.5 1/s) still left only 24°."""
    dsc = dsc_linearization(20.0, 5.0, 0.01)
    tsmc20 = tsmc_linearization(20.0, 1.0, 11, 13, 20.0, 1e-3)
    tsmc_old = tsmc_linearization(20.0, 1.0, 11, 13, 2.5, 1e-3)
    delay = 0.5 * PERIOD_S
    assert loop_margins(dsc, 0.0, delay)[1] > 65.0
    assert loop_margins(tsmc20, 0.0, delay)[1] > 65.0
    wc, pm, gm = loop_margins(dsc, MK_TAU_S, delay)
    assert 12.0 < wc < 17.0 and pm < 15.0 and gm < 9.0
    assert loop_margins(tsmc20, MK_TAU_S, delay)[1] < 0.0
    assert loop_margins(tsmc_old, MK_TAU_S, delay)[1] < 30.0


@pytest.mark.parametrize("law", ["dsc", "tsmc"])
def test_the_lag_compensation_gives_the_law_back_its_margins(law):
    """G from the rule: the actuator T_a it leaves keeps PM ≥ 45°, GM ≥ 6 dB; no lag, no compensation;
    G grows with τ_esc (it is computed from it, not typed per vehicle)."""
    C = dsc_linearization(20.0, 5.0, 0.01) if law == "dsc" else tsmc_linearization(20.0, 1.0, 11, 13, 10.0, 1e-3)
    g_mk, t_a = lag_compensation_gain(MK_TAU_S, PERIOD_S, C)
    _, pm, gm = loop_margins(C, t_a, 0.5 * PERIOD_S)
    assert pm >= 45.0 - 1e-6 and gm >= 6.0
    assert 0.005 < t_a < 0.05
    # the discrete ESC step with G: 1 − e^(−h/T_a) = G (1 − e^(−h/τ))
    assert g_mk * (1.0 - math.exp(-PERIOD_S / MK_TAU_S)) == pytest.approx(1.0 - math.exp(-PERIOD_S / t_a))
    assert lag_compensation_gain(0.0, PERIOD_S, C)[0] == 1.0
    assert lag_compensation_gain(1e-4, PERIOD_S, C)[0] == 1.0
    assert lag_compensation_gain(0.05, PERIOD_S, C)[0] < g_mk


def _roll_step(law: str, deg: float = 10.0, duration_s: float = 3.0):
    """mk_quad in hover at 5 m flying onboard law ``law``; a ``deg`` roll step at 0.2 s. Returns
    (t after the step s, roll deg)."""
    params = with_attitude_controller(load_vehicle("mk_quad"), law)
    v = SimVehicle(params)
    v.reset(position_ned=(0.0, 0.0, -5.0), hovering=True)
    v.set_armed(True)
    half = math.radians(deg) / 2.0
    step = (math.cos(half), math.sin(half), 0.0, 0.0)
    dt = 0.004
    t, roll = [], []
    for k in range(int(round(duration_s / dt))):
        v.set_attitude_target(step if k * dt >= 0.2 else (1.0, 0.0, 0.0, 0.0), v.hover_thrust_norm())
        v.advance(dt)
        w, x, y, z = v.state.q_wxyz
        t.append(v.t - 0.2)
        roll.append(math.degrees(math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))))
    t, roll = np.array(t), np.array(roll)
    return t[t > 0.0], roll[t > 0.0]


@pytest.mark.parametrize("law", ["tsmc_gndob", "dsc"])
def test_onboard_law_holds_a_10_deg_roll_step_on_mk_quad(law):
    """Sim alone, lock-step. Before the compensation (measured): the DSC half overshot to 15.6° and rang at
    1.7 Hz (1.2° peak to peak after 2 s), then flipped after lift-off in hover_wind; the TSMC half (rate
    2.5 1/s) took 0.39 s to 63 % (PX4's loop on this vehicle: 0.10 s)."""
    t, roll = _roll_step(law)
    late = roll[t > t[-1] - 1.0]
    assert roll.max() < 12.0                       # overshoot < 20 %
    assert late.max() - late.min() < 0.2           # no ringing left
    assert abs(late.mean() - 10.0) < 0.5
    t63 = t[np.argmax(roll > 6.3)]
    assert t63 < 0.2
    assert make_custom_attitude(with_attitude_controller(load_vehicle("mk_quad"), law)).lag_gain > 3.0


@pytest.mark.parametrize("label", ["tsmc_gndob+onboard", "ppdsc+onboard"])
def test_onboard_half_takes_off_hovers_and_lands_on_mk_quad(label):
    """Whole offboard flight, fast mode, on the paper's rig vehicle: take-off, 20 s hover at 1 m (still air
    before the fans), landing. Before the compensation ppdsc+onboard hit the ground at 11.6 s (seed 1)."""
    from gcs.trials.config import load_trial
    from tests.short_flight import assert_holds_and_lands

    assert_holds_and_lands(load_trial("hover_wind_onboard_mk").select([label]).with_duration(20.0), 0.05)


def test_the_target_is_tilt_first_then_a_weighted_share_of_the_yaw():
    """PX4's shaping (MC_YAW_WEIGHT): a pure tilt target is kept, a pure yaw error is cut to the weight,
    a weight of 1 returns the target itself."""
    level = np.array([1.0, 0.0, 0.0, 0.0])
    tilt = np.array([math.cos(0.2), math.sin(0.2), 0.0, 0.0])            # 0.4 rad roll
    yaw = np.array([math.cos(0.5), 0.0, 0.0, math.sin(0.5)])             # 1 rad yaw
    assert np.allclose(tilt_prioritized_target(level, tilt, 0.4), tilt)
    shaped = tilt_prioritized_target(level, yaw, 0.4)
    assert 2.0 * math.atan2(shaped[3], shaped[0]) == pytest.approx(0.4)
    both = np.array([math.cos(0.2) * math.cos(0.5), math.sin(0.2) * math.cos(0.5), -math.sin(0.2) * math.sin(0.5),
                     math.cos(0.2) * math.sin(0.5)])                      # yaw 1 rad ⊗ roll 0.4 rad
    assert np.allclose(tilt_prioritized_target(level, both, 1.0), both)
    # the thrust axis of the shaped target is the target's
    def z_axis(q):
        w, x, y, z = q
        return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    assert np.allclose(z_axis(tilt_prioritized_target(level, both, 0.4)), z_axis(both))
    assert make_custom_attitude(with_attitude_controller(load_vehicle("mk_quad"), "dsc")).yaw_weight == 0.4


def _yaw_after_a_saturating_tilt(duration_s: float = 10.0) -> np.ndarray:
    """quad2kg_18in in hover at 50 m flying the onboard DSC half, a constant 0.3 N·m yaw torque (seed 002's
    eq. 71 order), and a 50 Hz target stream (the station's rate) that tilts 45° about the roll/pitch
    diagonal within 0.06 s at 2× the hover collective, holds 2 s, and comes back level: the kind of command
    the station sends at the seed 002 spiral's entry. Returns the unwrapped heading (deg) every 4 ms."""
    params = with_attitude_controller(load_vehicle("quad2kg_18in"), "dsc")
    v = SimVehicle(params)
    v.reset(position_ned=(0.0, 0.0, -50.0), hovering=True)
    v.set_armed(True)
    v.set_external_disturbance((0.0, 0.0, 0.0), (0.0, 0.0, 0.3))
    hover = v.hover_thrust_norm()
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    dt, heading, unwrapped, prev = 0.004, [], 0.0, 0.0
    for k in range(int(round(duration_s / dt))):
        t = k * dt
        if k % 5 == 0:                                         # 50 Hz: held between updates
            s = min(max((t - 0.5) / 0.06, 0.0), 1.0) if t < 2.5 else max(1.0 - (t - 2.5) / 0.06, 0.0)
            th = math.radians(45.0) * s
            q = (math.cos(th / 2.0), *(math.sin(th / 2.0) * axis))
            v.set_attitude_target(q, min(1.0, hover * (1.0 + s) / math.cos(th)))
        v.advance(dt)
        w, x, y, z = v.state.q_wxyz
        psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        unwrapped += (psi - prev + math.pi) % (2.0 * math.pi) - math.pi
        prev = psi
        heading.append(math.degrees(unwrapped))
    return np.array(heading)


def test_onboard_dsc_stops_its_yaw_after_a_saturating_tilt_on_quad2kg_18in():
    """Sim alone, lock-step: the seed 002 spiral's yaw spin in small. Before the bounds (measured): the
    target steps' ẋ4d pulses saturate the rotors, the mixer gives up yaw first, the 0.3 N·m torque turns
    the heading and the law as printed (desired yaw rate up to 2 K3 = 40 rad/s, no bound) keeps it
    spinning: 1906° in 10 s, 810° in the last 3 s. With PX4's MC_*RATE_MAX on x̄4 and the target steps'
    share of ẋ4d bounded at the rotors' angular-acceleration authority it slips one turn during the
    saturated tilt (the yaw authority, 0.12 N·m/N, cannot hold 0.3 N·m there) and then holds the
    heading exactly (0.0° span in the last 3 s)."""
    heading = _yaw_after_a_saturating_tilt()
    late = heading[-750:]                                      # the last 3 s
    assert late.max() - late.min() < 5.0
    assert abs((heading[-1] + 180.0) % 360.0 - 180.0) < 5.0   # back on the target heading (mod a turn)
    assert abs(heading[-1]) <= 365.0                           # at most the one slip
