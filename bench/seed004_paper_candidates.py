"""Seed 004 in paper mode: which reading of VTF / RMSEEFD / RMSEETD, and what the unprinted settings do.

Seed 004 gives equations only for ISE and ITAE (section 5, indices (1)-(2)); MIA is "sin⁻¹ φ1" (eq. 2's
φ1, i.e. the inclination) and VTF, RMSEEFD, RMSEETD are names only ("Variance of thrust force", "Root
mean square error of estimated force / torque disturbances"). This script runs the four controllers of
configs/trials/step_seed004_paper.toml on the ideal wrench plant (gcs.trials.ideal_plant), records the
commanded force vector, the wrench the plant feels and the estimates, and prints:

1. every reading of VTF and of the two RMSEs against Table 2 (no reading is picked here);
2. the closed form of the zero-start error of a bandwidth-w ESO, against the measured RMSEETD;
3. the paper's plant with rotor saturation (eq. 4: τ = Φ u(F), eq. 3's clip) for every controller,
   which the paper names as the cause of PPDSC's estimate deviations in 0-0.3 s (section 5, Fig. 6b/7);
4. sensitivity to what the paper leaves unprinted: step size, simulated duration (= index window),
   the observers' initial state.

    python bench/seed004_paper_candidates.py
"""

from __future__ import annotations

import contextlib
import copy
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from gcs.control.estimators import neso  # noqa: E402
from gcs.trials import ideal_plant  # noqa: E402
from gcs.trials.reproduction.paper import SEED004_TABLE2  # noqa: E402
from plant_sim.autopilot import dsc_attitude  # noqa: E402

TRIAL = Path(__file__).resolve().parent.parent / "configs" / "trials" / "step_seed004_paper.toml"
CONTROLLERS = ("ppdsc", "ppaisc", "seed004_pid", "seed004_adrc")


@contextlib.contextmanager
def recorded(plant_saturation: bool | str = False, eso_start_at_truth: bool = False, trial=None):
    """Patch the runner to record u_T (station force, NED), the wrench [τ, T] the plant feels and the
    rotor forces it comes from; optionally clip the plant's rotor forces (seed 004 eq. 3-4) and/or start
    both observers at the true disturbance."""
    rec = {"u": [], "wrench": [], "rotors": []}
    orig_aff, orig_make, orig_step = ideal_plant.attitude_from_force, ideal_plant.make_attitude, \
        ideal_plant.IdealWrenchPlant.step
    orig_neso_reset = neso.VelocityEso.reset
    v = trial.vehicle
    Phi = dsc_attitude.plus_mixer(v["arm_m"], v["torque_coeff"])
    Phi_inv = np.linalg.inv(Phi)
    desat = dsc_attitude.DscAttitudeController(trial.inertia, saturate=True, arm_m=v["arm_m"],
                                               torque_coeff=v["torque_coeff"], rotor_min_N=v["rotor_min_N"],
                                               rotor_max_N=v["rotor_max_N"])
    fd_acc = np.asarray(trial.disturbance["force_ned"], float)
    td_acc = np.asarray(trial.disturbance["torque_frd"], float)

    def aff(u, yaw):
        rec["u"].append(np.asarray(u, float).copy())
        return orig_aff(u, yaw)

    def make(tr, c):
        a = orig_make(tr, c)
        if eso_start_at_truth and hasattr(a.fn, "__self__") and hasattr(a.fn.__self__, "d_hat"):
            a.fn.__self__.d_hat = td_acc.copy()           # rad/s², the attitude ESO's state
        return a

    def step(self, T, tau, fd, td, dt):
        F = Phi_inv @ np.concatenate([np.asarray(tau, float), [T]])   # eq. 4: [τp τq τr τf] = Φ F
        if plant_saturation == "yaw_first":
            F = desat._yaw_first(F)          # the onboard law's desaturation: yaw given up first, then eq. 3
        if plant_saturation:
            F = np.clip(F, v["rotor_min_N"], v["rotor_max_N"])          # eq. 3
            w = Phi @ F
            tau, T = w[:3], float(w[3])
        rec["wrench"].append(np.concatenate([np.asarray(tau, float), [T]]))
        rec["rotors"].append(F)
        return orig_step(self, T, tau, fd, td, dt)

    def neso_reset(self):
        orig_neso_reset(self)
        if eso_start_at_truth:
            self.d_hat = [float(c) for c in fd_acc]

    ideal_plant.attitude_from_force = aff
    ideal_plant.make_attitude = make
    ideal_plant.IdealWrenchPlant.step = step
    neso.VelocityEso.reset = neso_reset
    try:
        yield rec
    finally:
        ideal_plant.attitude_from_force = orig_aff
        ideal_plant.make_attitude = orig_make
        ideal_plant.IdealWrenchPlant.step = orig_step
        neso.VelocityEso.reset = orig_neso_reset


def fly(trial, controller, **kw):
    with recorded(trial=trial, **kw) as rec:
        run = ideal_plant.run_ideal(trial, controller)
    n = len(rec["wrench"])                       # plant steps (the last sample is not stepped)
    return run, {k: np.asarray(rec[k][:n]) for k in rec}


def readings(trial, run, rec, window_s=None):
    """Every reading of the three unprinted indices, on the window [0, window_s] (default: the trial's)."""
    t1 = trial.window[1] if window_s is None else window_s
    sel = run.t[:len(rec["wrench"])] <= t1 + 1e-9
    u, wr, F = rec["u"][sel], rec["wrench"][sel], rec["rotors"][sel]
    out = {
        "VTF var(sum F_i) [ours]": float(np.var(wr[:, 3])),
        "VTF var(F_i), 4 rotors pooled": float(np.var(F)),
        "VTF mean_i var(F_i)": float(np.mean(np.var(F, axis=0))),
        "VTF sum_i var(F_i)": float(np.sum(np.var(F, axis=0))),
        "VTF trace cov(u_T) (force vector, NED)": float(np.sum(np.var(u, axis=0))),
        "VTF sum var(tau_p,tau_q,tau_r,tau_f)": float(np.sum(np.var(wr, axis=0))),
    }
    sel_all = run.t <= t1 + 1e-9
    m, J = trial.mass, np.asarray(trial.inertia)
    if run.metrics["rmse_force_est"] is not None:
        e = (run.f_est - run.f_true)[sel_all] / m                       # m/s²
        out["EFD norm, m/s^2 [ours]"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
        out["EFD norm, N"] = out["EFD norm, m/s^2 [ours]"] * m
        out["EFD sum of per-axis RMSE, m/s^2"] = float(np.sum(np.sqrt(np.mean(e * e, axis=0))))
        out["EFD per-axis mean RMSE, m/s^2"] = float(np.mean(np.sqrt(np.mean(e * e, axis=0))))
        out["EFD norm, from t=1 s, m/s^2"] = float(np.sqrt(np.mean(np.sum(e[run.t[sel_all] >= 1.0] ** 2, axis=1))))
    if run.tq_est is not None:
        e = (run.tq_est - run.tq_true)[sel_all] / J                     # rad/s²
        out["ETD norm, rad/s^2 [ours]"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
        out["ETD norm, N m"] = float(np.sqrt(np.mean(np.sum((e * J) ** 2, axis=1))))
        out["ETD sum of per-axis RMSE, rad/s^2"] = float(np.sum(np.sqrt(np.mean(e * e, axis=0))))
        out["ETD norm, from t=1 s, rad/s^2"] = float(np.sqrt(np.mean(np.sum(e[run.t[sel_all] >= 1.0] ** 2, axis=1))))
    return out


def paper_of(controller, label):
    p = SEED004_TABLE2.get(controller)
    if p is None:
        return None
    return p[3] if label.startswith("VTF") else p[4] if label.startswith("EFD") else p[5]


def table(trial, title, controllers=CONTROLLERS, **kw):
    print(f"\n## {title}")
    print(f"{'controller':14s} {'ISE':>8s} {'ITAE':>8s} {'MIA':>8s} {'VTF':>8s} {'RMSEEFD':>8s} {'RMSEETD':>8s}"
          f"  max F_i (N)  min F_i (N)")
    for c in controllers:
        run, rec = fly(trial, c, **kw)
        m = run.metrics
        sel = run.t[:len(rec["wrench"])] <= trial.window[1] + 1e-9
        vtf = float(np.var(rec["wrench"][sel, 3]))      # the thrust the plant feels (after any plant clip)
        vals = [m["ise"], m["itae"], m["mia_deg"], vtf, m["rmse_force_est"], m["rmse_torque_est"]]
        print(f"{c:14s} " + " ".join("       –" if v is None else f"{v:8.4f}" for v in vals)
              + f"  {np.max(rec['rotors']):10.3f}  {np.min(rec['rotors']):10.3f}"
              + ("  (crashed)" if m["crashed"] else ""))
        p = SEED004_TABLE2.get(c)
        if p:
            print(f"{'  vs paper':14s} " + " ".join("       –" if (v is None or q is None) else
                                                    f"{100 * (v / q - 1):+7.0f}%" for v, q in zip(vals, p)))


def main() -> None:
    base = ideal_plant.load_ideal_trial(TRIAL)
    print("# seed 004 paper mode: candidate readings (paper Table 2 in brackets, difference in %)")
    print("\n## 1. readings of VTF / RMSEEFD / RMSEETD (plant as in the trial file)")
    for c in CONTROLLERS:
        run, rec = fly(base, c)
        print(f"\n{c}")
        for label, val in readings(base, run, rec).items():
            p = paper_of(c, label)
            extra = f"   [{p:.4f}] {100 * (val / p - 1):+6.0f} %" if p else ""
            print(f"  {label:45s} {val:9.4f}{extra}")

    print("\n## 2. zero-start error of an ESO with the double pole at -w on a constant disturbance d")
    print("   e(t) = |d| (1 + w t) e^(-w t)  ->  RMSE over [0, T] ≈ |d| sqrt(5 / (4 w T))")
    w, T = 5.0, base.window[1]
    dn = float(np.linalg.norm(base.disturbance["torque_frd"]))
    fn = float(np.linalg.norm(base.disturbance["force_ned"]))
    print(f"   w = {w:g} rad/s (printed w2), T = {T:g} s: torque |d_eta| = {dn:.4f} rad/s^2 -> {dn * math.sqrt(5 / (4 * w * T)):.4f};"
          f" force |d_xi| = {fn:.4f} m/s^2 -> {fn * math.sqrt(5 / (4 * w * T)):.4f}")
    print(f"   an RMSE above |d| needs the estimate to overshoot: paper RMSEETD {SEED004_TABLE2['ppaisc'][5]} ... "
          f"{SEED004_TABLE2['seed004_adrc'][5]} vs |d_eta| = {dn:.4f}")

    table(base, "3a. as the trial file (plant takes the commanded wrench)")
    table(base, "3b. plant with rotor saturation, eq. 3-4, for every controller", plant_saturation=True)
    table(base, "3c. as 3b, yaw given up first (the onboard law's desaturation) before eq. 3",
          plant_saturation="yaw_first")

    if "--quick" in sys.argv:
        return
    print("\n## 4a. step size (substeps as in the trial)")
    for dt in (0.0005, 0.001, 0.002, 0.005, 0.01):
        tr = copy.deepcopy(base)
        tr.dt = dt
        table(tr, f"dt = {dt:g} s")

    print("\n## 4b. simulated duration = index window [0, T]")
    for T in (5.0, 10.0, 20.0):
        tr = copy.deepcopy(base)
        tr.duration, tr.window = T, (0.0, T)
        table(tr, f"T = {T:g} s")

    print("\n## 4c. the baselines' gains (seed 004 prints none: 'arrived at by trial and error')")
    for label, c, over in (("seed004_pid tr95 = 2 s", "seed004_pid", {"feedback": {"tr95_s": 2.0}}),
                           ("seed004_pid tr95 = 3 s", "seed004_pid", {"feedback": {"tr95_s": 3.0}}),
                           ("seed004_pid tr95 = 4 s (config)", "seed004_pid", {}),
                           ("seed004_adrc TD tr95 = 1.5 s", "seed004_adrc", {"feedback": {"td_tr95_s": 1.5}}),
                           ("seed004_adrc TD tr95 = 2.5 s (config)", "seed004_adrc", {}),
                           ("seed004_adrc ESO 1.6 Hz", "seed004_adrc", {"estimator": {"observer_hz": 1.6}})):
        tr = copy.deepcopy(base)
        merged = copy.deepcopy(tr.controller_overrides.get(c, {}))
        for k, v in over.items():
            merged.setdefault(k, {}).update(v)
        tr.controller_overrides[c] = merged
        table(tr, label, controllers=(c,))

    table(base, "4d. both observers start at the true disturbance (no zero-start transient)", eso_start_at_truth=True)


if __name__ == "__main__":
    main()
