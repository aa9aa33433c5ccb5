"""Trial metrics on synthetic signals with answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.trials import metrics as M


def make_record(t, err, *, q=None, thrust=None, f_est=None, f_true=None, tq_est=None, tq_true=None,
                landed=None, ref=(0.0, 0.0, -1.0), u=None):
    n = len(t)
    reference = np.tile(np.array(ref, dtype=float), (n, 1))
    nan3 = np.full((n, 3), np.nan)
    return M.TrialRecord(
        t=np.asarray(t, dtype=float),
        position_ned=reference + np.asarray(err, dtype=float),
        reference_ned=reference,
        q_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)) if q is None else np.asarray(q, dtype=float),
        rotor_thrust_N=np.full((n, 4), 3.0) if thrust is None else np.asarray(thrust, dtype=float),
        landed=np.zeros(n, dtype=bool) if landed is None else np.asarray(landed),
        force_true_ned_N=np.zeros((n, 3)) if f_true is None else np.asarray(f_true, dtype=float),
        force_est_ned_N=nan3.copy() if f_est is None else np.asarray(f_est, dtype=float),
        torque_true_frd_Nm=np.zeros((n, 3)) if tq_true is None else np.asarray(tq_true, dtype=float),
        torque_est_frd_Nm=nan3.copy() if tq_est is None else np.asarray(tq_est, dtype=float),
        force_cmd_ned_N=nan3.copy() if u is None else np.asarray(u, dtype=float),
    )


def test_sine_error_statistics_match_closed_form():
    # e_y = A sin(2π t) over whole periods: MAE = 2A/π, RMS = A/√2, MaxAE = A
    t = np.arange(0.0, 10.0, 0.001)
    A = 0.05
    err = np.zeros((t.size, 3))
    err[:, 1] = A * np.sin(2 * np.pi * t)
    err[:, 0] = 0.01           # constant 1 cm on x
    err[:, 2] = -0.02          # constant -2 cm on z
    m, crash = M.score(make_record(t, err), (0.0, 10.0), mass_kg=1.5)
    assert crash is None
    assert m.mae_cm[1] == pytest.approx(2 * A / math.pi * 100, rel=1e-3)
    assert m.rms_cm[1] == pytest.approx(A / math.sqrt(2) * 100, rel=1e-3)
    assert m.max_cm[1] == pytest.approx(A * 100, rel=1e-4)
    assert m.mae_cm[0] == pytest.approx(1.0) and m.rms_cm[0] == pytest.approx(1.0) and m.max_cm[0] == pytest.approx(1.0)
    assert m.mae_cm[2] == pytest.approx(2.0) and m.max_cm[2] == pytest.approx(2.0)


def test_window_excludes_samples_outside():
    t = np.arange(0.0, 10.0, 0.02)
    err = np.zeros((t.size, 3))
    err[t < 5.0, 1] = 1.0      # 100 cm before 5 s, zero after
    m, _ = M.score(make_record(t, err), (5.0, 10.0), mass_kg=1.5)
    assert m.max_cm == [0.0, 0.0, 0.0]
    m2, _ = M.score(make_record(t, err), (0.0, 10.0), mass_kg=1.5)
    assert m2.max_cm[1] == pytest.approx(100.0)


def test_ise_and_itae_of_constant_and_ramp_errors():
    t = np.linspace(0.0, 4.0, 4001)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.5
    err[:, 2] = -0.5
    # ISE = ∫ (0.25 + 0.25) dt over 4 s = 2.0 ; ITAE = ∫ t (0.5 + 0.5) dt = T²/2 = 8.0
    assert M.ise(t, err) == pytest.approx(2.0, rel=1e-9)
    assert M.itae(t, err) == pytest.approx(8.0, rel=1e-6)
    # a ramp e = t on one axis: ISE = T³/3, ITAE = ∫ t·t dt = T³/3
    ramp = np.zeros((t.size, 3))
    ramp[:, 1] = t
    assert M.ise(t, ramp) == pytest.approx(64.0 / 3.0, rel=1e-5)
    assert M.itae(t, ramp) == pytest.approx(64.0 / 3.0, rel=1e-5)
    # ITAE time is counted from the window start
    assert M.itae(t + 10.0, err, t0=10.0) == pytest.approx(8.0, rel=1e-6)


def test_inclination_from_quaternion():
    ang = np.radians([0.0, 10.0, 30.0, 90.0])
    # rotation about body x (roll) and about an axis in the horizontal plane at 45 deg
    q_roll = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * ang, 0 * ang], axis=1)
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    q_mix = np.stack([np.cos(ang / 2), axis[0] * np.sin(ang / 2), axis[1] * np.sin(ang / 2), 0 * ang], axis=1)
    np.testing.assert_allclose(M.inclination_deg(q_roll), [0, 10, 30, 90], atol=1e-9)
    np.testing.assert_allclose(M.inclination_deg(q_mix), [0, 10, 30, 90], atol=1e-9)
    # pure yaw is not an inclination
    q_yaw = np.array([[math.cos(0.5), 0.0, 0.0, math.sin(0.5)]])
    assert M.inclination_deg(q_yaw)[0] == pytest.approx(0.0, abs=1e-9)
    assert M.max_inclination_deg(q_roll) == pytest.approx(90.0)


def test_thrust_variance_of_alternating_total():
    # total thrust alternates 10 and 14 N -> variance 4 N²
    thrust = np.array([[2.5] * 4, [3.5] * 4] * 50)
    assert M.thrust_variance(thrust) == pytest.approx(4.0)


def test_estimate_rmse_ignores_missing_estimates_and_is_none_without_any():
    n = 100
    truth = np.zeros((n, 3))
    truth[:, 1] = 2.0
    est = truth.copy()
    est[:, 1] += 0.3
    est[:, 0] += 0.4           # error norm 0.5 everywhere
    est[:10] = np.nan          # no estimate yet for the first samples
    assert M.estimate_rmse(est, truth) == pytest.approx(0.5)
    assert M.estimate_rmse(np.full((n, 3), np.nan), truth) is None


def test_control_effort_is_zero_at_hover_force():
    n = 50
    u = np.tile([0.0, 0.0, -1.5 * M.GRAVITY], (n, 1))
    assert M.control_effort(u, 1.5) == pytest.approx(0.0, abs=1e-12)
    u[:, 1] = 3.0
    assert M.control_effort(u, 1.5) == pytest.approx(3.0)


def test_crash_detection_flyaway_tilt_ground_and_clean():
    t = np.arange(0.0, 20.0, 0.02)
    clean = np.zeros((t.size, 3))
    assert M.detect_crash(make_record(t, clean)) is None
    far = clean.copy()
    far[t > 15.0, 0] = 4.0
    assert M.detect_crash(make_record(t, far)).startswith("fly-away: position error > 3 m from t=15.02 s")
    ang = np.where(t > 12.0, np.radians(80.0), 0.0)
    q = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * ang, 0 * ang], axis=1)
    assert M.detect_crash(make_record(t, clean, q=q)).startswith("loss of control")
    landed = t > 14.0
    assert M.detect_crash(make_record(t, clean, landed=landed)).startswith("ground contact")
    # on the ground before airborne_after_s is fine (take-off)
    assert M.detect_crash(make_record(t, clean, landed=t < 5.0)) is None
    nan_err = clean.copy()
    nan_err[100, 2] = np.nan
    assert M.detect_crash(make_record(t, nan_err)) == "non-finite vehicle state"


def test_score_fills_estimate_rmse_and_json_object():
    t = np.arange(0.0, 10.0, 0.02)
    err = np.zeros((t.size, 3))
    f_true = np.zeros((t.size, 3))
    f_true[:, 1] = 1.0
    f_est = f_true + np.array([0.0, 0.2, 0.0])
    m, crash = M.score(make_record(t, err, f_true=f_true, f_est=f_est), (0.0, 10.0), mass_kg=1.5)
    doc = m.to_json()
    assert set(doc) == {"mae_cm", "rms_cm", "max_cm", "ise", "itae", "mia_deg", "vtf",
                        "rmse_force_est_N", "rmse_torque_est_Nm"}
    assert doc["rmse_force_est_N"] == pytest.approx(0.2)
    assert doc["rmse_torque_est_Nm"] is None
    assert doc["vtf"] == pytest.approx(0.0)


def test_quiet_window_diagnostics_find_a_limit_cycle_and_its_period():
    t = np.arange(0.0, 30.0, 0.02)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.05 * np.sin(2 * np.pi * t / 1.25)    # 5 cm, 0.8 Hz limit cycle on x
    err[:, 1] = 0.002 * np.sin(2 * np.pi * t / 7.0)
    m, _ = M.score(make_record(t, err), (0.0, 30.0), 1.5, quiet_window_s=(10.0, 20.0))
    assert m.extra["quiet_rms_cm_x"] == pytest.approx(5.0 / math.sqrt(2), rel=0.02)
    assert m.extra["quiet_period_s"] == pytest.approx(1.25, rel=0.03)
    assert M.dominant_period_s(t[:5], err[:5, 0]) is None


def test_all_zero_estimate_counts_as_no_estimate():
    truth = np.ones((50, 3))
    assert M.estimate_rmse(np.zeros((50, 3)), truth) is None
    assert not M.has_estimate(np.zeros((50, 3))) and M.has_estimate(np.full((50, 3), 0.1))


def test_per_rotor_thrust_variance():
    thrust = np.array([[1.0, 2.0, 3.0, 4.0], [3.0, 2.0, 1.0, 4.0]] * 10)   # rotors 1, 3 vary by ±1 N
    assert M.rotor_thrust_variance(thrust) == pytest.approx((1.0 + 0.0 + 1.0 + 0.0) / 4)
    assert M.thrust_variance(thrust) == pytest.approx(0.0)                    # the total does not change


def test_oscillation_detector_finds_limit_cycles_not_noise_or_gusts():
    from gcs.trials.metrics import detect_oscillation

    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 0.02)
    quiet = np.column_stack([rng.normal(0, 0.003, t.size) for _ in range(3)])
    assert detect_oscillation(t, quiet) is None                       # mocap-like noise, 3 mm
    cycle = quiet.copy()
    cycle[:, 1] += 0.05 * np.sin(2 * np.pi * 0.9 * t)                 # 10 cm peak to peak at 0.9 Hz
    osc = detect_oscillation(t, cycle)
    assert osc is not None and osc["axis"] == "y" and osc["kind"] == "sustained"
    assert osc["period_s"] == pytest.approx(1 / 0.9, rel=0.1)
    growing = quiet.copy()
    growing[:, 0] += 0.002 * np.exp(0.4 * t) * np.sin(2 * np.pi * 1.2 * t)   # 2 mm → 11 cm
    osc = detect_oscillation(t, growing)
    assert osc is not None and osc["axis"] == "x"
    gust = quiet.copy()
    gust[:, 1] += 0.15 * (1 - np.exp(-np.clip(t - 4.0, 0, None) / 0.5)) * np.exp(-np.clip(t - 4.0, 0, None) / 2.0)
    assert detect_oscillation(t, gust) is None                        # one push and recovery: not periodic
