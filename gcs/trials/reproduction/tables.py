"""The Markdown tables of docs/REPRODUCTION.md: paper rows beside ours, one function per table."""

from __future__ import annotations

from typing import Any

from gcs.trials.reproduction.paper import (AGREE_TOLERANCE, HOVER_ROWS, RATIO_TOLERANCE, SEED002_TABLE1,
                                           SEED004_TABLE2, SPIRAL_ROWS, STEP_ROWS, PaperRow)
from gcs.trials.reproduction.results import (by_label, extra_mean, fmt, fmt_paper_vec, fmt_pct, fmt_pm, fmt_vec3,
                                             metric_stats)


def hover_section(runs: list[dict[str, Any]], rows: tuple[PaperRow, ...], baseline: str, title: str) -> tuple[str, list[str]]:
    """A Markdown table: paper vs ours per row, with the wind-axis ratios; returns (text, differing labels)."""
    groups = by_label(runs)
    base_runs = groups.get(baseline, [])
    base_ours = metric_stats(base_runs, "max_cm", 1)[0] if base_runs else None
    base_paper = next(r for r in rows if r.label == baseline).max_cm[1]
    lines = [f"### {title}", "",
             "| controller (paper table) | source | MAE x y z (cm) | RMS x y z (cm) | MaxAE x y z (cm) | "
             "MaxAE_y / PI | verdict |",
             "|---|---|---|---|---|---|---|"]
    differing: list[str] = []
    for row in rows:
        ours = groups.get(row.label, [])
        paper_ratio = row.max_cm[1] / base_paper
        lines.append(f"| {row.paper_name} ({row.table}) | paper | {fmt_paper_vec(row.mae_cm)} | {fmt_paper_vec(row.rms_cm)} | "
                     f"{fmt_paper_vec(row.max_cm)} | {paper_ratio:.2f} | |")
        if not ours:
            lines.append(f"| `{row.label}` | ours | not run | | | | – |")
            continue
        crashed = sum(1 for r in ours if r["crashed"])
        my_y = metric_stats(ours, "max_cm", 1)[0]
        ratio = (my_y / base_ours) if (my_y is not None and base_ours) else None
        if crashed:
            verdict = f"**crashed** ({crashed}/{len(ours)})"
            differing.append(row.label)
        elif row.label == baseline:
            err = abs(my_y - row.max_cm[1]) / row.max_cm[1]
            if baseline == "pi":
                verdict = f"calibrated ({err * 100:.0f} % off 15.63 cm)"
            else:
                verdict = f"prediction ({(my_y / row.max_cm[1] - 1) * 100:+.0f} % on MaxAE_y)"
                if err > AGREE_TOLERANCE:
                    verdict = "**differs**: " + verdict
                    differing.append(row.label)
        elif ratio is not None and abs(ratio - paper_ratio) <= RATIO_TOLERANCE:
            verdict = "agrees"
        elif ratio is not None and _agrees_elsewhere(row, rows, ratio, base_paper):
            verdict = "differs from this run; agrees with the paper's other run (either may be held)"
        else:
            verdict = "**differs**"
            differing.append(row.label)
        lines.append(f"| `{row.label}` | ours (n={len(ours)}) | {fmt_vec3(ours, 'mae_cm')} | {fmt_vec3(ours, 'rms_cm')} | "
                     f"{fmt_vec3(ours, 'max_cm')} | {fmt(ratio)} | {verdict} |")
    extra = [label for label in groups if label not in {r.label for r in rows}]
    for label in extra:
        ours = groups[label]
        my_y = metric_stats(ours, "max_cm", 1)[0]
        # an extra "X+variant" row is compared with its own "X" row when the trial flies one
        own_base = label.split("+", 1)[0] if "+" in label else None
        ref_y = metric_stats(groups[own_base], "max_cm", 1)[0] if own_base in groups else base_ours
        ratio = (my_y / ref_y) if (my_y is not None and ref_y) else None
        lines.append(f"| `{label}` (not in the paper) | ours (n={len(ours)}) | {fmt_vec3(ours, 'mae_cm')} | "
                     f"{fmt_vec3(ours, 'rms_cm')} | {fmt_vec3(ours, 'max_cm')} | {fmt(ratio)} | – |")
    return "\n".join(lines) + "\n", sorted(set(differing), key=differing.index)


def _agrees_elsewhere(row: PaperRow, rows: tuple[PaperRow, ...], ratio: float, base_paper: float) -> bool:
    """Whether ``ratio`` agrees with another paper row of the same controller (ADRC: Tables I and III)."""
    return any(other is not row and other.label == row.label
               and abs(ratio - other.max_cm[1] / base_paper) <= RATIO_TOLERANCE for other in rows)


def step_section(runs: list[dict[str, Any]]) -> str:
    groups = by_label(runs)
    keys = ("ise", "itae", "mia_deg", "vtf", "rmse_force_est_N", "rmse_torque_est_Nm")
    lines = ["| controller | source | ISE (m²s) | ITAE (m s²) | MIA (deg) | VTF (N²) | RMSE F̂ (N) | RMSE τ̂ (N m) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, ours_label, vals in STEP_ROWS:
        lines.append(f"| {name} | paper | " + " | ".join(fmt(v, 4) for v in vals) + " |")
        if ours_label and ours_label in groups:
            rs = groups[ours_label]
            lines.append(f"| `{ours_label}` | ours (n={len(rs)}) | "
                         + " | ".join(fmt_pm(metric_stats(rs, k), len(rs), 4) for k in keys) + " |")
    paired = {o for _, o, _ in STEP_ROWS if o}
    for label, rs in groups.items():
        if label not in paired:
            lines.append(f"| `{label}` | ours (n={len(rs)}) | "
                         + " | ".join(fmt_pm(metric_stats(rs, k), len(rs), 4) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def yaw_authority_note(vehicle: str, torque_Nm: float) -> str:
    """How much yaw torque the vehicle's rotors can make at hover, next to a disturbance torque."""
    from plant_sim.params import load_vehicle

    p = load_vehicle(vehicle)
    t_hover = p.weight_N / p.rotor_count
    authority = p.rotor_count * min(t_hover, p.max_thrust_N - t_hover) * p.torque_coeff_m
    return (f"at hover its {p.rotor_count} rotors can make at most ≈ {authority:.2f} N·m of yaw torque"
            f" (torque coefficient {p.torque_coeff_m:g} m), against a yaw disturbance of {torque_Nm:g} N·m and more.")


def spiral_section(runs: list[dict[str, Any]]) -> str:
    groups = by_label(runs)
    lines = ["| controller | source | RMS x y z (m) | yaw turns | notes |", "|---|---|---|---|---|"]
    for name, _, vals in SPIRAL_ROWS:
        lines.append(f"| {name} | paper | " + " ".join(f"{v:.4f}" for v in vals) + " | | |")
    for label, rs in groups.items():
        cells = []
        for i in range(3):
            m, s = metric_stats(rs, "rms_cm", i)
            cells.append("–" if m is None else (f"{m / 100:.4f}" + (f" ± {s / 100:.4f}" if len(rs) > 1 else "")))
        crashed = [r for r in rs if r["crashed"]]
        turns = extra_mean(rs, "yaw_turns")
        note = f"crashed {len(crashed)}/{len(rs)}: {(crashed[0].get('extra') or {}).get('crash_reason')}" if crashed else ""
        lines.append(f"| `{label}` | ours (n={len(rs)}) | " + " ".join(cells) + f" | {fmt(turns, 1)} | {note} |")
    return "\n".join(lines) + "\n"


def diagnostics_section(runs: list[dict[str, Any]]) -> str:
    """Per label: still-air hover before the disturbance (limit cycles), estimate quality, effort."""
    groups = by_label(runs)
    lines = ["| controller | still-air RMS x y z (cm) | still-air period (s) | RMSE F̂ (N) | effort (N) | crashed |",
             "|---|---|---|---|---|---|"]
    for label, rs in groups.items():
        q = " ".join(fmt(extra_mean(rs, f"quiet_rms_cm_{a}")) for a in "xyz")
        lines.append(f"| `{label}` | {q} | {fmt(extra_mean(rs, 'quiet_period_s'))} | "
                     f"{fmt(metric_stats(rs, 'rmse_force_est_N')[0], 3)} | {fmt(extra_mean(rs, 'effort_N'), 3)} | "
                     f"{sum(1 for r in rs if r['crashed'])}/{len(rs)} |")
    return "\n".join(lines) + "\n"


def input_model_section(runs: list[dict[str, Any]]) -> str:
    """Per observer: MaxAE_y, its ratio to PI, still-air RMS y and crashes, delay_lag vs paper."""
    groups = by_label(runs)
    base = metric_stats(groups.get("pi", []), "max_cm", 1)[0]
    lines = ["| observer | input model | MaxAE_y (cm) | MaxAE_y / PI | still-air RMS y (cm) | crashed |",
             "|---|---|---|---|---|---|"]
    for label in groups:
        if label == "pi" or label.endswith("_paper"):
            continue
        for name, kind in ((label, "delay_lag"), (f"{label}_paper", "paper (as printed)")):
            ours = groups.get(name)
            if not ours:
                continue
            y = metric_stats(ours, "max_cm", 1)[0]
            quiet = extra_mean(ours, "quiet_rms_cm_y")
            crashed = sum(1 for r in ours if r["crashed"])
            lines.append(f"| `{label}` | {kind} | {fmt_pm(metric_stats(ours, 'max_cm', 1), len(ours))} | "
                         f"{fmt(y / base if (y is not None and base) else None)} | {fmt(quiet)} | {crashed}/{len(ours)} |")
    return "\n".join(lines) + "\n"


def sensitivity_section(canonical: list[dict[str, Any]], variants: list[tuple[str, list[dict[str, Any]]]],
                        canonical_name: str) -> str:
    """MaxAE_y and its ratio to PI per controller: canonical trial vs each variant, and the paper."""
    groups = [(canonical_name, by_label(canonical))] + [(name, by_label(runs)) for name, runs in variants]
    bases = [metric_stats(g.get("pi", []), "max_cm", 1)[0] for _, g in groups]
    paper_pi = HOVER_ROWS[0].max_cm[1]
    header = "| controller | " + " | ".join(f"MaxAE_y (cm), {name} | ratio" for name, _ in groups) + " | paper ratio |"
    lines = [header, "|---|" + "---|---|" * len(groups) + "---|"]
    seen = set()
    for row in HOVER_ROWS:
        if row.label in seen or not any(row.label in g for _, g in groups):
            continue
        seen.add(row.label)
        cells = []
        for (_, g), base in zip(groups, bases):
            y = metric_stats(g.get(row.label, []), "max_cm", 1)[0]
            cells += [fmt(y), fmt(y / base if (y is not None and base) else None)]
        paper = " / ".join(f"{r.max_cm[1] / paper_pi:.2f}" for r in HOVER_ROWS if r.label == row.label)
        lines.append(f"| `{row.label}` | " + " | ".join(cells) + f" | {paper} |")
    return "\n".join(lines) + "\n"


def seed002_paper_section(result: dict[str, Any]) -> str:
    """Markdown: seed 002 Table 1 against the paper-mode run (gcs.trials.ideal_plant)."""
    lines = ["| controller | RMS x (m) | RMS y (m) | RMS z (m) | paper x y z (m) | difference x / y / z |",
             "|---|---|---|---|---|---|"]
    for run in result.get("runs", []):
        m = run["metrics"]
        paper = SEED002_TABLE1.get(run["controller"])
        rms = m["rms_m"]
        diff = " / ".join(fmt_pct(rms[i], paper[i]) for i in range(3)) if paper else "–"
        lines.append(f"| `{run['controller']}` | {rms[0]:.4f} | {rms[1]:.4f} | {rms[2]:.4f} | "
                     + (" ".join(f"{v:g}" for v in paper) if paper else "–") + f" | {diff} |")
    return "\n".join(lines) + "\n"


def seed004_paper_section(result: dict[str, Any]) -> str:
    """Markdown: seed 004 Table 2 against the paper-mode run (disturbance RMSEs in m/s², rad/s²)."""
    keys = ("ise", "itae", "mia_deg", "vtf", "rmse_force_est", "rmse_torque_est")
    lines = ["| controller | source | ISE | ITAE | MIA (deg) | VTF | RMSEEFD | RMSEETD |",
             "|---|---|---|---|---|---|---|---|"]
    for run in result.get("runs", []):
        m = run["metrics"]
        paper = SEED004_TABLE2.get(run["controller"])
        if paper:
            lines.append(f"| {run['controller']} | paper | " + " | ".join(fmt(v, 4) for v in paper) + " |")
        lines.append(f"| `{run['controller']}` | paper mode | " + " | ".join(fmt(m.get(k), 4) for k in keys) + " |")
        if paper:
            lines.append("| | difference | " + " | ".join(fmt_pct(m.get(k), p) for k, p in zip(keys, paper)) + " |")
    return "\n".join(lines) + "\n"


def seed002_004_rig_section(runs_by_trial: dict[str, list[dict[str, Any]]]) -> str:
    """Markdown: the new controllers (and the others flown beside them) on the rig, fast mode."""
    lines = ["| trial | controller | RMS x y z (cm) | MaxAE x y z (cm) | ISE | MIA (deg) | crashed |",
             "|---|---|---|---|---|---|---|"]
    for trial, runs in runs_by_trial.items():
        for label, rs in by_label(runs).items():
            crashed = sum(1 for r in rs if r.get("crashed"))
            lines.append(f"| {trial} | `{label}` | {fmt_vec3(rs, 'rms_cm')} | {fmt_vec3(rs, 'max_cm')} | "
                         f"{fmt_pm(metric_stats(rs, 'ise'), len(rs), 3)} | {fmt_pm(metric_stats(rs, 'mia_deg'), len(rs), 1)} | "
                         f"{crashed}/{len(rs)} |")
    return "\n".join(lines) + "\n"


# Why the seed 004 paper-mode gaps remain, measured by bench/seed004_paper_candidates.py on the trial as
# committed (0.002 s, 10 s). Static text: the numbers are that script's, rerun it to check them.
SEED004_PAPER_WHY = "\n".join([
    "**Why the gaps (measured, `python bench/seed004_paper_candidates.py`).** Seed 004 gives an equation only"
    " for ISE and ITAE (section 5, indices (1)–(2): ∫(x_e²+y_e²+z_e²)dt and ∫t(|x_e|+|y_e|+|z_e|)dt, ours"
    " by the trapezoid rule on 0–10 s) and for MIA (index (3), sin⁻¹‖φ1‖ with eq. 2's φ1 = the horizontal"
    " part of the unit thrust vector: the inclination, ours). VTF, RMSEEFD and RMSEETD (indices (4)–(6))"
    " are names only, so none of ours is a misreading; the disturbances are accelerations (eq. 1 adds d_ξ"
    " to v̇ and d_η to ω̇; eq. 2's d1 = (d_x, d_y), d3 = … + d_φ). Per row, PPDSC / PPAISC / CPID / ADRC:",
    "",
    "| item | PPDSC | PPAISC | CPID | ADRC |",
    "|---|---|---|---|---|",
    "| paper VTF | 2.9834 | 2.2569 | 3.3635 | 3.0931 |",
    "| VTF: var(Σ F_i), total thrust (**ours**) | 1.845 | 1.847 | 0.057 | 0.074 |",
    "| VTF: var of the 4 rotor forces pooled | 0.257 | 0.215 | 0.089 | 0.088 |",
    "| VTF: Σ_i var(F_i) | 0.713 | 0.549 | 0.044 | 0.038 |",
    "| VTF: trace cov(u_T), the force vector | 2.329 | 2.246 | 0.296 | 0.231 |",
    "| VTF: Σ var(τ_p, τ_q, τ_r, τ_f) | 1.846 | 1.847 | 0.057 | 0.074 |",
    "| paper RMSEEFD | 1.5764 | 0.6319 | – | 1.8140 |",
    "| RMSEEFD: ‖d̂_ξ − d_ξ‖ RMS, m/s² (**ours**) / in N | 0.293 / 0.227 | 0.283 / 0.219 | – | 1.116 / 0.863 |",
    "| RMSEEFD: Σ of per-axis RMSE, m/s² | 0.435 | 0.418 | – | 1.930 |",
    "| paper RMSEETD | 3.2063 | 2.1411 | – | 4.0141 |",
    "| RMSEETD: ‖d̂_η − d_η‖ RMS, rad/s² (**ours**) / in N·m | 0.260 / 0.0015 | 0.260 / 0.0015 | – | 0.260 / 0.0015 |",
    "| RMSEETD: Σ of per-axis RMSE, rad/s² | 0.428 | 0.428 | – | 0.428 |",
    "",
    "- *RMSEETD (−88…−94 %)*: ours is, for all three rows, the zero-start transient of the printed w2 = 5"
    " observer: a double pole at −w leaves e(t) = ‖d_η‖(1 + w t)e^(−w t), RMS over 10 s"
    " ‖d_η‖√(5/(4 w T)) = 0.2593 against 0.2600 measured; started at the true disturbance it is 0.006–0.011."
    " The paper's 2.14–4.01 exceed ‖d_η‖ = 1.64 itself (PPDSC's RMSEEFD 1.58 exceeds ‖d_ξ‖ = 0.81): an"
    " estimate that stays between 0 and d cannot, so the paper's estimates swing beyond the disturbance."
    " Its observer is one joint NESO per subsystem (eqs. 15–23, feedback gains from S1⁻¹W1 up to w1³ with"
    " the gain matrices χ1–χ4 NOT printed); ours are per-channel linear ESOs at the printed bandwidths."
    " Without χ1–χ4 the gap is not closable; no reading above comes within 20 % either.",
    "- *RMSEEFD (−55 / −81 %)*: the same zero-start transient (w1 = 5) alone gives 0.13 of our 0.28–0.29, the"
    " maneuver the rest (started at the truth: 0.16–0.17). The paper names its PPDSC deviation (0–0.3 s) as rotor"
    " limits unmodelled in the ESO (section 5, Fig. 6b/7; eq. 4 applies Φ u(F) after the eq. 3 clip)."
    " Measured with that plant clip for every row: a plain eq. 3 clip makes our PPDSC diverge (ISE 4418:"
    " its saturated yaw demand tilts the vehicle); giving up yaw first leaves every PPDSC index within 1 %"
    " except RMSEETD 0.26 → 0.33: what takes our PPDSC's rotor forces out of range (−1.03…6.74 N) is its yaw"
    " torque, and clipping it does not produce the paper's deviation. The trial keeps the unclipped plant.",
    "- *VTF (−38 / −18 %; CPID, ADRC −98 %)*: the readings span 0.04–2.3, none within 20 % on all rows (the"
    " force-vector reading matches PPAISC to 0 % and no row else; the text supports none of them over the"
    " others). The thrust varies only in the start transient, so VTF scales as 1/T and the RMSEs as 1/√T"
    " with the simulated duration, which seed 004 does not print: T = 5 / 10 / 20 s gives PPAISC VTF"
    " 3.69 / 1.85 / 0.92, RMSEETD 0.37 / 0.26 / 0.18, while PPDSC's and PPAISC's ISE, ITAE, MIA move < 0.1 %. Step size (not"
    " printed) 0.5–10 ms: PPDSC VTF 1.80–2.10, ISE 1.50–1.42, ITAE 1.20–1.01, MIA 20.1–22.9°, RMSEs ±5 %.",
    "- *CPID and ADRC rows (ITAE +26 / +37 %, MIA −37 / −57 %, VTF −98 %, ADRC ISE +22 %)*: seed 004 prints"
    " no gains for them (\"arrived at by trial and error\"), so these rows measure our choices: CPID"
    " tr95 = 2 / 3 / 4 s (config 4) gives ISE 1.16 / 1.25 / 2.27, ITAE 1.93 / 1.05 / 3.03, MIA 44 / 40 / 12°,"
    " VTF 2.98 / 0.58 / 0.057; ADRC TD tr95 1.5 s (config 2.5): ISE 1.83, ITAE 1.42, MIA 15.9°, VTF 0.15,"
    " RMSEEFD 3.36; ADRC ESO 1.6 Hz (config 0.8): MIA 20.2°, RMSEEFD 0.78. No setting meets all indices;"
    " the configs keep their documented choices (not tuned to Table 2).",
    "- *Force/torque reading of d (N, N·m)*: infeasible on Table 1's rotors: d_ψ = 0.5 N·m against the yaw"
    " authority c·2(F_max − F_min) = 0.056 N·m.",
])
