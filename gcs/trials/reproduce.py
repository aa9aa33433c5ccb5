"""Regenerate docs/REPRODUCTION.md: our trial numbers beside the papers' published rows.

    python -m gcs.trials.reproduce                   # run every trial (fast mode), write the doc
    python -m gcs.trials.reproduce --seeds 5         # campaigns: mean ± std over 5 turbulence seeds
    python -m gcs.trials.reproduce --from-runs DIR   # rebuild the doc from an earlier run's results.json files

Trials: ``hover_wind`` (seed 003 Tables I-IV), ``hover_wind_torque`` (Table V), ``step_ma2022``
(seed 004 Table 2 indices), ``spiral_quad2kg`` (seed 002 Table 1 RMS). Outputs of each trial go to
``DIR/<trial>/`` (results.json, tables, plots, tlogs); the document goes to ``docs/REPRODUCTION.md``.

Verdict rule (stated in the document): a row *agrees* when our wind-axis ratio MaxAE_y / MaxAE_y(PI)
is within ±0.15 of the paper's ratio, otherwise it *differs* and the likely reason is given. A
controller with two paper rows (ADRC: Tables I and III) may be held against either.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from plant_sim.configfile import REPO_ROOT, ConfigError

DOC_PATH = REPO_ROOT / "docs" / "REPRODUCTION.md"
#: A row agrees when |our MaxAE_y / PI − the paper's| is at most this (issue 9's acceptance rule).
RATIO_TOLERANCE = 0.15
#: A baseline row that is a prediction (Table V's PI) agrees on magnitude within this relative error.
AGREE_TOLERANCE = 0.25


@dataclass(frozen=True)
class PaperRow:
    label: str                          # our run label in the trial
    paper_name: str
    table: str
    mae_cm: tuple[float, float, float]
    rms_cm: tuple[float, float, float]
    max_cm: tuple[float, float, float]


# seed 003, Tables I-IV ([x y z] cm; the "MSE (cm)" column is an RMS)
HOVER_ROWS = (
    PaperRow("pi", "PI", "I", (0.94, 3.58, 0.53), (1.13, 5.25, 0.72), (2.81, 15.63, 2.67)),
    PaperRow("adrc", "ADRC", "I", (0.88, 2.16, 0.85), (1.13, 3.68, 1.23), (3.31, 16.0, 6.38)),
    PaperRow("adrc", "ADRC (second run)", "III", (0.50, 1.518, 1.01), (0.65, 2.23, 1.27), (2.15, 7.45, 3.69)),
    PaperRow("mrac", "MRAC", "I", (0.45, 1.72, 1.02), (0.55, 2.69, 1.29), (1.86, 9.50, 4.01)),
    PaperRow("imrac", "I-MRAC", "II", (0.58, 1.44, 0.51), (0.77, 2.07, 0.67), (2.24, 8.01, 2.44)),
    PaperRow("pi_eso", "PI + ESO", "IV", (0.78, 1.65, 0.68), (0.97, 2.23, 0.90), (3.07, 8.66, 3.13)),
    PaperRow("pi_do", "PI + DO", "IV", (0.67, 1.53, 0.53), (0.89, 2.24, 0.68), (2.39, 9.85, 2.55)),
    PaperRow("pi_adaptive", "PI + Adaptive", "IV", (0.62, 1.14, 0.59), (0.79, 2.21, 0.80), (2.12, 9.57, 3.67)),
)
# seed 003, Table V (PI with tr95 = 2 s, with and without the attitude ESO)
TORQUE_ROWS = (
    PaperRow("pi_tr2", "PI_pos (tr95 = 2 s)", "V", (0.56, 2.31, 0.53), (0.75, 3.94, 0.74), (2.72, 14.05, 3.52)),
    PaperRow("pi_tr2+att_eso", "PI_pos + ESO_att", "V", (0.71, 1.95, 0.52), (0.94, 2.99, 0.69), (3.50, 7.78, 2.49)),
)
# seed 004, Table 2: ISE, ITAE, MIA (deg), VTF, RMSEEFD, RMSEETD
STEP_ROWS = (
    ("cascade PID", "px4_cascade", (2.3334, 2.4060, 19.5259, 3.3635, None, None)),
    ("ADRC", "adrc", (1.8498, 1.9539, 23.8298, 3.0931, 1.8140, 4.0141)),
    ("PPDSC", None, (1.6102, 1.2179, 22.3933, 2.9834, 1.5764, 3.2063)),
    ("PPAISC", None, (1.69476, 1.2330, 15.0335, 2.2569, 0.6319, 2.1411)),
)
# seed 002, Table 1: RMS error (m) [x y z]
SPIRAL_ROWS = (
    ("FT generalized NDOB + TSMC (proposed)", None, (0.1418, 0.1471, 0.0346)),
    ("adaptive backstepping", None, (0.1675, 0.4125, 0.2144)),
    ("PD", None, (0.4993, 0.8987, 0.9023)),
)

TRIALS = ("hover_wind", "hover_wind_torque", "hover_wind_input_models", "step_ma2022", "spiral_quad2kg")
#: The observers flown with their input model (delay_lag) and as printed in the paper (NAME_paper).
INPUT_MODELS = "hover_wind_input_models"

#: Fixed explanations appended to the document (how the numbers are made, known limits).
NOTES: dict[str, str] = {
    "How these numbers are made": (
        "Every run is a whole offboard flight: the ground station (`gcs.station.GroundStation`: MAVLink link,"
        " offboard session, the controller, the setpoint builder) streams setpoints, arms, switches to"
        " OFFBOARD, takes off to the hover point, holds it (or follows the step/spiral), then lands and"
        " disarms, against the bundled simulated PX4 vehicle (`plant_sim`: 1 kHz rigid body, rotors with"
        " ESC lag, battery, drag and rotor H-force on the air-relative velocity, centre-of-pressure torque,"
        " PX4-like attitude/rate control, 50 Hz mocap). Fast mode runs both in one process on simulated"
        " time with the same MAVLink bytes through an in-memory pipe that applies the 40 ms uplink delay;"
        " `gcs trial --realtime` runs the same trial against a `plant-sim serve` subprocess over UDP, and"
        " `tests/test_trial_realtime.py` checks the two modes agree on MaxAE_y within 10 %. Errors are the"
        " sim's true position minus the reference (not the noisy, delayed measurement the station flies on),"
        " sampled at the 50 Hz station ticks over the trial's metrics window. Per-run files (results.json,"
        " tables, plots, tlogs) are in the output folder printed by the command."),
    "Known limits": (
        "The paper's rig and ours share the published numbers (mass, inertia, ESC lag, 40 ms, 50 Hz, ~5 m/s"
        " along y, fans at 25/55 s); everything else is a documented choice in `configs/vehicles/mk_quad.toml`"
        " and `configs/trials/hover_wind.toml` (drag coefficients up to the one calibrated gain, centre of"
        " pressure, fan ramp, turbulence, mocap noise, PX4-like attitude gains). The torque-rejection rows"
        " (Table V) use the sim's onboard attitude ESO; no ground-station controller estimates torque, so"
        " RMSE τ̂ is only reported where that ESO runs. Injected disturbances (seeds 002/004) exist only in"
        " fast mode. Table I and Table III give two different ADRC runs; both are compared with the same"
        " `adrc` results."),
}

#: Likely reasons when a row differs from the paper (written after looking at the runs; see the
#: document for the numbers they refer to). Keys are run labels.
REASONS: dict[str, str] = {
    "pi_do": ("This DO is not the paper's as printed: it models its input path (uplink delay, ESC lag, the"
              " attitude loop; `input_model = \"delay_lag\"`), which is why it tracks the force so closely. The"
              " paper's DO as printed (the commanded force felt at once) is unstable in z on this rig (see the"
              " input-model table below), so the paper's rig evidently had less lag in its thrust path than this"
              " one, or its DO ran at a lower bandwidth than the printed L = 2π·1.1 Hz rule gives."),
    "pi_tr2": ("On this rig the tr95 = 2 s PI is stable (still-air RMS well under 1 cm) and stiffer than the"
               " tr95 = 3 s PI, so it holds the fan steps much better; the paper's Table V PI peak (14.05 cm) is"
               " nearly its Table I PI's (15.63 cm at tr95 = 3 s), which this rig does not reproduce: with the"
               " calibrated drag, a 1.5× faster position loop cuts the peak by about 2.4× here."),
    "pi_tr2+att_eso": ("The attitude ESO has almost nothing left to reject: mk_quad's attitude and rate gains are"
                       " autotuned (plant_sim.autopilot.autotune), and the stiffer rate loop itself holds the wind"
                       " torque — a constant 0.1 N·m roll torque step tilts the vehicle by 0.42° peak with these"
                       " gains (0.39° with the ESO) against 2.46° (1.82°) with PX4's default gains"
                       " (tests/test_sim_autopilot.py). The paper's rig ran PX4's attitude loop, whose defaults leave"
                       " the torque to the ESO; on the PX4-default rig here the tr95 = 2 s PI limit-cycles, so the"
                       " pair cannot be flown there either."),
}


# --- loading results -------------------------------------------------------------------------------

def load_runs(results_json: Path) -> list[dict[str, Any]]:
    """The runs of a results.json; each gets ``_dir``, the folder its relative file paths start from."""
    with Path(results_json).open(encoding="utf-8") as fh:
        runs = json.load(fh)["runs"]
    for r in runs:
        r["_dir"] = str(Path(results_json).parent)
    return runs


def by_label(runs: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        out.setdefault((r.get("extra") or {}).get("label", r["controller"]), []).append(r)
    return out


def _mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return None, None
    m = sum(vals) / len(vals)
    s = math.sqrt(sum((v - m) ** 2 for v in vals) / len(vals))
    return m, s


def metric_stats(runs: list[dict[str, Any]], key: str, axis: int | None = None) -> tuple[float | None, float | None]:
    vals = []
    for r in runs:
        v = r["metrics"].get(key)
        if axis is not None:
            v = None if v is None else v[axis]
        vals.append(v)
    return _mean_std(vals)


def _f(v: float | None, digits: int = 2) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _pm(ms: tuple[float | None, float | None], n: int, digits: int = 2) -> str:
    m, s = ms
    if m is None:
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if n > 1 and s is not None else f"{m:.{digits}f}"


def _vec3(runs: list[dict[str, Any]], key: str) -> str:
    n = len(runs)
    return " ".join(_pm(metric_stats(runs, key, i), n) for i in range(3))


def _paper_vec(v: tuple[float, float, float]) -> str:
    return " ".join(f"{x:g}" for x in v)


# --- document sections ----------------------------------------------------------------------------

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
        lines.append(f"| {row.paper_name} ({row.table}) | paper | {_paper_vec(row.mae_cm)} | {_paper_vec(row.rms_cm)} | "
                     f"{_paper_vec(row.max_cm)} | {paper_ratio:.2f} | |")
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
        lines.append(f"| `{row.label}` | ours (n={len(ours)}) | {_vec3(ours, 'mae_cm')} | {_vec3(ours, 'rms_cm')} | "
                     f"{_vec3(ours, 'max_cm')} | {_f(ratio)} | {verdict} |")
    extra = [label for label in groups if label not in {r.label for r in rows}]
    for label in extra:
        ours = groups[label]
        my_y = metric_stats(ours, "max_cm", 1)[0]
        # an extra "X+variant" row is compared with its own "X" row when the trial flies one
        own_base = label.split("+", 1)[0] if "+" in label else None
        ref_y = metric_stats(groups[own_base], "max_cm", 1)[0] if own_base in groups else base_ours
        ratio = (my_y / ref_y) if (my_y is not None and ref_y) else None
        lines.append(f"| `{label}` (not in the paper) | ours (n={len(ours)}) | {_vec3(ours, 'mae_cm')} | "
                     f"{_vec3(ours, 'rms_cm')} | {_vec3(ours, 'max_cm')} | {_f(ratio)} | – |")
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
        lines.append(f"| {name} | paper | " + " | ".join(_f(v, 4) for v in vals) + " |")
        if ours_label and ours_label in groups:
            rs = groups[ours_label]
            lines.append(f"| `{ours_label}` | ours (n={len(rs)}) | "
                         + " | ".join(_pm(metric_stats(rs, k), len(rs), 4) for k in keys) + " |")
    paired = {o for _, o, _ in STEP_ROWS if o}
    for label, rs in groups.items():
        if label not in paired:
            lines.append(f"| `{label}` | ours (n={len(rs)}) | "
                         + " | ".join(_pm(metric_stats(rs, k), len(rs), 4) for k in keys) + " |")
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
        turns = _extra_mean(rs, "yaw_turns")
        note = f"crashed {len(crashed)}/{len(rs)}: {(crashed[0].get('extra') or {}).get('crash_reason')}" if crashed else ""
        lines.append(f"| `{label}` | ours (n={len(rs)}) | " + " ".join(cells) + f" | {_f(turns, 1)} | {note} |")
    return "\n".join(lines) + "\n"


def _extra_mean(runs: list[dict[str, Any]], key: str) -> float | None:
    return _mean_std([(r.get("extra") or {}).get(key) for r in runs])[0]


def diagnostics_section(runs: list[dict[str, Any]]) -> str:
    """Per label: still-air hover before the disturbance (limit cycles), estimate quality, effort."""
    groups = by_label(runs)
    lines = ["| controller | still-air RMS x y z (cm) | still-air period (s) | RMSE F̂ (N) | effort (N) | crashed |",
             "|---|---|---|---|---|---|"]
    for label, rs in groups.items():
        q = " ".join(_f(_extra_mean(rs, f"quiet_rms_cm_{a}")) for a in "xyz")
        lines.append(f"| `{label}` | {q} | {_f(_extra_mean(rs, 'quiet_period_s'))} | "
                     f"{_f(metric_stats(rs, 'rmse_force_est_N')[0], 3)} | {_f(_extra_mean(rs, 'effort_N'), 3)} | "
                     f"{sum(1 for r in rs if r['crashed'])}/{len(rs)} |")
    return "\n".join(lines) + "\n"


def explain(label: str, runs: list[dict[str, Any]], baseline_runs: list[dict[str, Any]],
            paper_ratio: float | None, baseline: str, fans: tuple[float, float] | None = None,
            no_delay_ratio: float | None = None) -> str:
    """The likely reason a row differs, from what the runs themselves show (plus REASONS notes)."""
    parts: list[str] = []
    crashed = [r for r in runs if r["crashed"]]
    if crashed:
        why = (crashed[0].get("extra") or {}).get("crash_reason") or "unknown"
        parts.append(f"crashed in {len(crashed)}/{len(runs)} runs (first: {why}).")
    qx, qy = _extra_mean(runs, "quiet_rms_cm_x"), _extra_mean(runs, "quiet_rms_cm_y")
    qz, bz = _extra_mean(runs, "quiet_rms_cm_z"), _extra_mean(baseline_runs, "quiet_rms_cm_z")
    bx, by = _extra_mean(baseline_runs, "quiet_rms_cm_x"), _extra_mean(baseline_runs, "quiet_rms_cm_y")
    period = _extra_mean(runs, "quiet_period_s")
    if qz is not None and bz is not None and qz > max(1.0, 3.0 * bz) and label != baseline:
        parts.append(f"It oscillates vertically in still air: RMS z {qz:.1f} cm before the fans (`{baseline}`:"
                     f" {bz:.1f} cm), a limit cycle of its z loop on this rig (thrust path: 40 ms uplink + ESC"
                     " τ = 0.1 s), which also couples into x/y.")
    if qx is not None and qy is not None:
        q = max(qx, qy)
        b = max(bx or 0.0, by or 0.0)
        if q > max(1.0, 3.0 * b) or q > 10.0:
            parts.append(
                f"It already oscillates in still air, before the fans: RMS x/y {qx:.1f}/{qy:.1f} cm"
                + (f" with a ≈{period:.1f} s period" if period else "")
                + (f" (`{baseline}`: {b:.1f} cm)." if label != baseline else ".")
                + " That is a limit cycle of this controller on the simulated rig (40 ms uplink + 20 ms sampling +"
                " 0.1 s ESC lag + the attitude loop in the actuation path), not a wind-rejection result: its"
                " wind-axis numbers are dominated by the oscillation. Likely cause: the loop gain (the feedback"
                " tuning, or an observer's poles at the paper's frequency) is too high for the phase lag of this"
                " actuation path; the paper's rig evidently had a less laggy one (faster attitude response).")
    ours = metric_stats(runs, "max_cm", 1)[0]
    base = metric_stats(baseline_runs, "max_cm", 1)[0]
    if not parts and fans is not None:
        mae_ratio = None
        m_ours, m_base = metric_stats(runs, "mae_cm", 1)[0], metric_stats(baseline_runs, "mae_cm", 1)[0]
        if m_ours is not None and m_base:
            mae_ratio = m_ours / m_base
        phases = [peak_phase((r.get("extra") or {}).get("max_t_s_y"), fans) for r in runs]
        counts = {p: phases.count(p) for p in dict.fromkeys(phases)}
        where = ", ".join(f"{p} in {n}/{len(runs)}" for p, n in counts.items())
        parts.append(f"Its MaxAE_y peaks fall at: {where}"
                     + (f"; its wind-axis MAE is {mae_ratio:.2f}× PI's" if mae_ratio is not None else "") + ".")
    if label == baseline and label != "pi":
        parts.append(f"This row is the table's own baseline, so its MaxAE_y is a prediction of magnitude, not a"
                     f" ratio: {_f(ours)} cm against the paper's"
                     f" {next((r.max_cm[1] for r in TORQUE_ROWS + HOVER_ROWS if r.label == label), float('nan')):g} cm.")
    elif ours is not None and base and paper_ratio is not None and \
            not any(p.startswith(("crashed", "It already")) for p in parts):
        ratio = ours / base
        measured = label in REASONS or bool(tracking_note(label, runs, fans))
        if measured:   # a measured cause follows: state the ratio, leave out the generic speculation
            parts.append(f"Ratio {ratio:.2f} against the paper's {paper_ratio:.2f}.")
        elif ratio > paper_ratio:
            rmse = metric_stats(runs, "rmse_force_est_N")[0]
            lead = "It also" if any(p.startswith("It oscillates") for p in parts) else "Stable, but it"
            parts.append(
                f"{lead} cuts the wind-axis peak less than on the paper's rig (ratio {ratio:.2f} vs"
                f" {paper_ratio:.2f})" + (f"; its force estimate is {rmse:.2f} N RMS off the sim's true"
                                          " disturbance" if rmse is not None else "") +
                ". Likely: the peak is a transient (a fan switch or a gust). The drag force (quadratic in the air speed) changes by"
                " ~3 N within about a second when the fans switch (and by ~1 N in a 0.5 m/s gust), and with ≈ 0.2–0.3 s of lag in the"
                " actuation path (40 ms uplink, 20 ms sampling, ESC τ = 0.1 s, attitude loop) no estimator can"
                " act before the vehicle has drifted (≈ ½·a·T², reference/paper_results.md §6); what the"
                " estimate removes afterwards shows in MAE/RMS more than in MaxAE. The paper's PI peak was"
                " evidently larger relative to that floor (its fans are \"step-like\"; see the fan-ramp"
                " sensitivity).")
            if no_delay_ratio is not None:
                closer = abs(no_delay_ratio - paper_ratio) < abs(ratio - paper_ratio) - 0.05
                parts.append(f"Without the 40 ms uplink delay its ratio is {no_delay_ratio:.2f}"
                             + (" — much closer to the paper's, which supports this." if closer and
                                abs(no_delay_ratio - paper_ratio) <= AGREE_TOLERANCE * paper_ratio else
                                " — closer to the paper's, consistent with this." if closer else
                                " — no closer to the paper's, so the delay is not the whole story."))
        else:
            parts.append(
                f"Better than the paper's ratio ({ratio:.2f} vs {paper_ratio:.2f}). Likely: the simulated wind is"
                " cleaner (a ramped step plus Dryden turbulence) than three real fans with their interaction with"
                " the rotor wash, so a disturbance estimate converges to a steadier value.")
    note = tracking_note(label, runs, fans) if label != baseline else ""
    if note:
        parts.append(note)
    if label in REASONS:
        parts.append(REASONS[label])
    return " ".join(parts) or "no explanation found in the data: investigate before trusting this row."


def estimator_tracking(runs: list[dict[str, Any]], fans: tuple[float, float], settle_s: float = 5.0) -> dict[str, float] | None:
    """Measured from the runs' Parquet series over the fans-on plateau (t_on + settle_s .. t_off), mean
    over seeds: mean wind-axis error (cm), the true disturbance force and its estimate F̂ along y (N,
    their ratio), and how far F̂ lags the true force (s, cross-correlation peak over the fans window).
    None when the series are not there."""
    try:
        import numpy as np
        import pandas as pd
    except ImportError:
        return None
    rows = []
    for r in runs:
        path = (r.get("extra") or {}).get("series")
        if path and not Path(path).is_absolute():
            path = Path(r.get("_dir", ".")) / path
        if not path or not Path(path).exists():
            continue
        s = pd.read_parquet(path, columns=["t_s", "pos_true_e_m", "pos_ref_e_m", "F_d_true_e_N", "F_hat_d_e_N"])
        t = s.t_s.to_numpy()
        plateau = (t >= fans[0] + settle_s) & (t <= fans[1])
        window = (t >= fans[0] - 2.0) & (t <= fans[1] + 5.0)
        f, fh = s.F_d_true_e_N.to_numpy(), s.F_hat_d_e_N.to_numpy()
        if not plateau.any() or not np.isfinite(fh[window]).all():
            continue
        a, b = f[window] - f[window].mean(), fh[window] - fh[window].mean()
        dt = float(np.median(np.diff(t)))
        lags = np.arange(0, int(1.0 / dt))
        corr = [float(np.dot(a[: len(a) - k], b[k:])) for k in lags]
        rows.append(((s.pos_true_e_m - s.pos_ref_e_m).to_numpy()[plateau].mean() * 100.0, f[plateau].mean(),
                     fh[plateau].mean(), lags[int(np.argmax(corr))] * dt))
    if not rows:
        return None
    m = [sum(c) / len(rows) for c in zip(*rows)]
    return {"mean_err_y_cm": m[0], "force_y_N": m[1], "estimate_y_N": m[2], "estimate_ratio": m[2] / m[1] if m[1] else float("nan"),
            "lag_s": m[3]}


def tracking_note(label: str, runs: list[dict[str, Any]], fans: tuple[float, float] | None) -> str:
    """A sentence of what the estimator did in the fans-on plateau (measured), with the adaptive laws'
    predicted steady state where the controller is one of them."""
    if fans is None:
        return ""
    m = estimator_tracking(runs, fans)
    if m is None or abs(m["estimate_y_N"]) < 1e-9:   # no series, or a controller without an estimator
        return ""
    text = (f"Measured over the fans-on plateau ({fans[0] + 5:g}–{fans[1]:g} s): the true wind-axis force is"
            f" {m['force_y_N']:.2f} N, its estimate F̂ {m['estimate_y_N']:.2f} N ({m['estimate_ratio']:.2f} of it),"
            f" lagging it by {m['lag_s'] * 1000:.0f} ms; mean y error {m['mean_err_y_cm']:+.2f} cm.")
    if label in ("mrac", "imrac", "pi_adaptive"):
        from gcs.control.registry import make_controller

        gains = make_controller(label, 1.5).key_gains()
        nu = gains.get("adaptive.nu", 0.0)
        text += (f" Nguyen's optimal modification (ν = {nu:g}, seed 003 eq. 22) makes the estimate converge to"
                 f" F/(1+ν) = {1 / (1 + nu):.2f}·F")
        if "ki" not in gains:
            predicted = nu / (1 + nu) * m["force_y_N"] / gains["kp"] * 100.0
            text += (f"; without an integrator the rest is held by k_p = {gains['kp']:.2f} N/m: a predicted offset of"
                     f" {predicted:.1f} cm, which alone is most of the paper's MaxAE_y of 9.5 cm (its MAE_y was"
                     " 1.72 cm). Faster adaptation does not remove an offset that the modification sets.")
        else:
            text += (f"; the adaptation rate γc(1+ν) = {gains.get('adaptive.rate_constant_per_s', 0) * (1 + nu):.2f} 1/s"
                     " (γ = 50 in the paper's scaling, Q = I: the paper does not give Q) is too slow to follow a"
                     " fan switch, so the PI integrator does the work and the peak stays PI's.")
    return text


def peak_phase(t_peak: float | None, fans: tuple[float, float]) -> str:
    """Which part of the fan schedule a peak time (s) belongs to."""
    if t_peak is None:
        return "unknown"
    t_on, t_off = fans
    if t_on <= t_peak <= t_on + 4.0:
        return "the fans-on transient"
    if t_off <= t_peak <= t_off + 4.0:
        return "the fans-off transient"
    if t_on + 4.0 < t_peak < t_off:
        return "a gust while the fans blow (turbulence)"
    return f"t = {t_peak:.0f} s (fans off)"


def fan_times(cfg) -> tuple[float, float] | None:
    """(t_on, t_off) of the trial's fan schedule, s, if it has one."""
    parts = cfg.wind.get("parts", [cfg.wind]) if cfg.wind else []
    for p in parts:
        if p.get("kind") == "schedule" and p.get("t_on_s") is not None and p.get("t_off_s") is not None:
            return float(p["t_on_s"]), float(p["t_off_s"])
    return None


def reasons_block(differing: list[str], runs_by_trial: dict[str, tuple[list[dict[str, Any]], tuple[PaperRow, ...], str]],
                  fans: tuple[float, float] | None = None,
                  no_delay: dict[str, list[dict[str, Any]]] | None = None) -> str:
    if not differing:
        return "Every row agrees within the stated tolerance.\n"
    out = []
    for label in differing:
        for runs, rows, baseline in runs_by_trial.values():
            groups = by_label(runs)
            if label not in groups:
                continue
            base_paper = next(r for r in rows if r.label == baseline).max_cm[1]
            paper_ratios = [r.max_cm[1] / base_paper for r in rows if r.label == label]
            nd = None
            if no_delay and baseline in no_delay and label in no_delay and baseline == "pi":
                y_nd = metric_stats(no_delay[label], "max_cm", 1)[0]
                b_nd = metric_stats(no_delay[baseline], "max_cm", 1)[0]
                nd = y_nd / b_nd if (y_nd is not None and b_nd) else None
            out.append(f"- `{label}`: " + explain(label, groups[label], groups.get(baseline, []),
                                                  paper_ratios[-1] if paper_ratios else None, baseline, fans, nd))
            break
    return "\n".join(out) + "\n"


def build_document(run_dirs: dict[str, Path], *, seeds: int, command: str, wall_s: float | None,
                   notes: dict[str, str] | None = None) -> str:
    from gcs.trials.config import load_trial

    hover_cfg = load_trial("hover_wind")
    parts = [
        "# Reproduction of the paper's hover-in-wind results",
        "",
        f"Generated by `{command}` on {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}"
        + (f" in {wall_s:.0f} s wall" if wall_s else "") + f"; {seeds} turbulence seed(s) per controller"
        " (mean ± population std when more than one). Do not edit by hand: rerun the command.",
        "",
        "## Scenario and the one calibrated constant",
        "",
        f"`configs/trials/hover_wind.toml`: {hover_cfg.description}",
        f"Metrics window {hover_cfg.metrics.window_s[0]:g}–{hover_cfg.metrics.window_s[1]:g} s of simulated time,"
        " per axis, position error = true position (sim) − reference, in cm.",
        "",
        f"**Calibration (done once):** the vehicle's air-relative drag coefficients (linear, quadratic and rotor"
        f" H-force, hence also the centre-of-pressure torque) are multiplied by `drag_gain = {hover_cfg.drag_gain:g}`"
        " so that `pi` (tr95 = 3 s) gives MaxAE_y within ±20 % of the paper's 15.63 cm. Nothing else was tuned"
        " to the tables: every other row is a prediction.",
        "",
        f"Verdict rule: a row agrees when our MaxAE_y / MaxAE_y(PI) is within ±{RATIO_TOLERANCE:.2f} of the"
        " paper's ratio (ADRC, with two paper runs, may be held against either). Ratios are taken against the PI"
        " row of the same table (an extra `X+variant` row: against its own `X` row).",
        "",
    ]
    differing_all: list[str] = []
    context: dict[str, tuple[list[dict[str, Any]], tuple[PaperRow, ...], str]] = {}
    diag: list[str] = []
    if "hover_wind" in run_dirs:
        runs = load_runs(run_dirs["hover_wind"] / "results.json")
        text, diff = hover_section(runs, HOVER_ROWS, "pi",
                                   "Tables I–IV (seed 003): force-disturbance rejection, `hover_wind`")
        parts += ["## Hover in wind", "", text, ""]
        differing_all += diff
        context["hover_wind"] = (runs, HOVER_ROWS, "pi")
        diag += ["`hover_wind`:", "", diagnostics_section(runs), ""]
    if "hover_wind_torque" in run_dirs:
        runs = load_runs(run_dirs["hover_wind_torque"] / "results.json")
        text, diff = hover_section(runs, TORQUE_ROWS, "pi_tr2", "Table V (seed 003): torque rejection, `hover_wind_torque`")
        parts += [text, ""]
        differing_all += diff
        context["hover_wind_torque"] = (runs, TORQUE_ROWS, "pi_tr2")
        diag += ["`hover_wind_torque`:", "", diagnostics_section(runs), ""]
    if differing_all:
        no_delay = by_label(load_runs(run_dirs[SENSITIVITY_NODELAY] / "results.json")) \
            if SENSITIVITY_NODELAY in run_dirs else None
        parts += ["### Where we differ, and why (measured)", "",
                  reasons_block(differing_all, context, fan_times(hover_cfg), no_delay), ""]
    if diag:
        parts += ["### Diagnostics behind the verdicts", "",
                  "Still air = the settled hover before the fans (`quiet_window_s` of the trial file, not scored);"
                  " RMSE F̂ = the controller's disturbance-force estimate against the sim's true aerodynamic force"
                  " over the metrics window; effort = RMS ‖u_T − m g‖.", ""] + diag
    variants = [(label, load_runs(run_dirs[key] / "results.json")) for key, label in
                ((SENSITIVITY, f"fan ramp {SENSITIVITY_RAMP_S:g} s"), (SENSITIVITY_NODELAY, "no uplink delay"),
                 (SENSITIVITY_PX4_GAINS, "PX4 default attitude gains"))
                if key in run_dirs]
    if "hover_wind" in run_dirs and variants:
        canonical_ramp = next((p.get("ramp_tau_s") for p in hover_cfg.wind.get("parts", [])
                               if p.get("kind") == "schedule"), None)
        parts += ["### Sensitivity: what the ratios depend on (not calibrated, not the canonical result)", "",
                  "Single changes to `hover_wind`, drag gain unchanged (so PI itself moves off 15.63 cm):"
                  " (1) the fan ramp, a documented CHOICE: the paper calls the fans \"step-like\" but gives no"
                  f" spin-up time; the canonical trial uses τ = {canonical_ramp:g} s, here τ = {SENSITIVITY_RAMP_S:g} s;"
                  " (2) the 40 ms uplink delay removed; (3) the second rig: the same vehicle with PX4's default"
                  f" attitude/rate gains (`configs/vehicles/{PX4_DEFAULT_VEHICLE}.toml`) instead of the derived"
                  " tuning. If the estimators get much closer to the paper's ratios without the delay while PI barely"
                  " moves, the delay/lag of the simulated actuation path is what limits them here.", "",
                  sensitivity_section(load_runs(run_dirs["hover_wind"] / "results.json"), variants,
                                      f"canonical (ramp {canonical_ramp:g} s, 40 ms)"), ""]
    if INPUT_MODELS in run_dirs:
        parts += ["### The observers' input model: as built and as printed in the paper", "",
                  "Each observer of `hover_wind`, flown with its input model (`input_model = \"delay_lag\"`: the"
                  " command reaches the vehicle after the uplink delay and acts through the ESC lag and the attitude"
                  " loop, `gcs/control/actuation.py`) and as the paper writes it (`NAME_paper`: the commanded force"
                  " is felt at once). Same trial, same seeds, drag gain unchanged.", "",
                  input_model_section(load_runs(run_dirs[INPUT_MODELS] / "results.json")), ""]
    if "step_ma2022" in run_dirs:
        parts += ["## Step to (1, 1, 1) with constant disturbances (seed 004 Table 2), `step_ma2022`", "",
                  "Seed 004's controllers (PPDSC, PPAISC) are not implemented here; its cascade PID is compared"
                  " with `px4_cascade` and its ADRC with ours. Indices as defined in `gcs/trials/metrics.py`"
                  " (window: 12 s from the step). Expect ours to be slower: they keep seed 003's tuning"
                  " (tr95 = 3 s), while seed 004 tuned all four controllers by hand to settle in ≈ 4–5 s, and"
                  " ITAE weights late errors by t. The disturbances are seed 004 eq. (1)'s accelerations turned"
                  " into a force and a torque (see the trial file).",
                  "", step_section(load_runs(run_dirs["step_ma2022"] / "results.json")), ""]
    if "spiral_quad2kg" in run_dirs:
        parts += ["## Spiral with time-varying disturbances (seed 002 Table 1), `spiral_quad2kg`", "",
                  "Seed 002's controllers are not implemented here; the rows give its published RMS errors for"
                  " scale, next to what our controllers achieve on the same spiral and disturbances. Seed 002's"
                  " plant takes any torque; ours has rotors: " + yaw_authority_note("quad2kg", 0.3) +
                  " 'yaw turns' counts how far the heading wandered in the window.",
                  "", spiral_section(load_runs(run_dirs["spiral_quad2kg"] / "results.json")), ""]
    parts += seed002_004_sections(run_dirs)   # seeds 002/004 (paper mode + rig): see the end of this file
    for title, text in (notes or {}).items():
        parts += [f"## {title}", "", text.rstrip(), ""]
    return "\n".join(parts).rstrip() + "\n"


SENSITIVITY_RAMP_S = 0.3
SENSITIVITY = "hover_wind_ramp03"
SENSITIVITY_NODELAY = "hover_wind_nodelay"
#: The second rig of the report: the same vehicle with PX4's default attitude/rate gains.
PX4_DEFAULT_VEHICLE = "mk_quad_px4default"
SENSITIVITY_PX4_GAINS = "hover_wind_px4gains"


def fan_ramp_variant(cfg, ramp_tau_s: float):
    """hover_wind with another fan ramp time constant (everything else, the drag gain too, unchanged)."""
    import copy
    import dataclasses

    wind = copy.deepcopy(cfg.wind)
    for part in wind.get("parts", []):
        if part.get("kind") == "schedule":
            part["ramp_tau_s"] = ramp_tau_s
    return dataclasses.replace(cfg, wind=wind, name=f"{cfg.name} (fan ramp {ramp_tau_s:g} s)").select(_paper_labels(cfg))


def no_delay_variant(cfg):
    """hover_wind without the 40 ms uplink delay (everything else unchanged)."""
    import dataclasses

    link = dataclasses.replace(cfg.link, uplink_delay_s=0.0)
    return dataclasses.replace(cfg, link=link, name=f"{cfg.name} (no uplink delay)").select(_paper_labels(cfg))


def rig_variant(cfg, vehicle: str, label: str):
    """hover_wind flown on another vehicle preset (e.g. PX4's default attitude gains), drag gain unchanged."""
    import dataclasses

    return dataclasses.replace(cfg, vehicle=vehicle, name=f"{cfg.name} ({label})").select(_paper_labels(cfg))


def _paper_labels(cfg) -> list[str]:
    """The trial's entries that have a row in the paper's Tables I-IV (the sensitivity runs need no others)."""
    paper = {r.label for r in HOVER_ROWS}
    return [e.label for e in cfg.entries if e.label in paper]


def run_all(out_root: Path, seeds: int, jobs: int | None, trials: tuple[str, ...] = TRIALS,
            sensitivity: bool = True) -> dict[str, Path]:
    from gcs.trials.cli import check_controllers, execute
    from gcs.trials.config import load_trial

    todo = [(name, load_trial(name)) for name in trials]
    if sensitivity and "hover_wind" in trials:
        todo.append((SENSITIVITY, fan_ramp_variant(load_trial("hover_wind"), SENSITIVITY_RAMP_S)))
        todo.append((SENSITIVITY_NODELAY, no_delay_variant(load_trial("hover_wind"))))
        if _preset_exists(PX4_DEFAULT_VEHICLE):
            todo.append((SENSITIVITY_PX4_GAINS, rig_variant(load_trial("hover_wind"), PX4_DEFAULT_VEHICLE,
                                                            "PX4 default attitude gains")))
    dirs = {}
    for name, cfg in todo:
        check_controllers(cfg)
        out = out_root / name
        code = execute(cfg, out, seeds=seeds, realtime=False, jobs=jobs, plots=True, quiet=False)
        if code != 0:
            print(f"reproduce: trial {name} had failures (exit {code}); its rows may be missing", file=sys.stderr)
        if (out / "results.json").exists():
            dirs[name] = out
    if "spiral_quad2kg" in trials or "step_ma2022" in trials:   # seeds 002/004: see the end of this file
        dirs.update(run_seed002_004(out_root, seeds, jobs))
    return dirs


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
            quiet = _extra_mean(ours, "quiet_rms_cm_y")
            crashed = sum(1 for r in ours if r["crashed"])
            lines.append(f"| `{label}` | {kind} | {_pm(metric_stats(ours, 'max_cm', 1), len(ours))} | "
                         f"{_f(y / base if (y is not None and base) else None)} | {_f(quiet)} | {crashed}/{len(ours)} |")
    return "\n".join(lines) + "\n"


def _preset_exists(vehicle: str) -> bool:
    return (REPO_ROOT / "configs" / "vehicles" / f"{vehicle}.toml").exists()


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
            cells += [_f(y), _f(y / base if (y is not None and base) else None)]
        paper = " / ".join(f"{r.max_cm[1] / paper_pi:.2f}" for r in HOVER_ROWS if r.label == row.label)
        lines.append(f"| `{row.label}` | " + " | ".join(cells) + f" | {paper} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.trials.reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="turbulence seeds per controller (default 3)")
    parser.add_argument("--out", default=None, help="folder for the trial outputs (default runs/reproduce-<time>)")
    parser.add_argument("--from-runs", default=None, help="skip running: use DIR/<trial>/results.json")
    parser.add_argument("--doc", default=str(DOC_PATH), help="where to write the document")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--trials", default=",".join(TRIALS), help="comma-separated subset of the trials")
    parser.add_argument("--no-sensitivity", action="store_true",
                        help=f"skip the sensitivity runs (hover_wind with fan ramp τ = {SENSITIVITY_RAMP_S:g} s; without the uplink delay)")
    args = parser.parse_args(argv)
    trials = tuple(t for t in args.trials.split(",") if t)
    t0 = time.monotonic()
    try:
        if args.from_runs:
            root = Path(args.from_runs)
            dirs = {t: root / t for t in trials + (SENSITIVITY, SENSITIVITY_NODELAY, SENSITIVITY_PX4_GAINS)
                    if (root / t / "results.json").exists()}
            seeds = max((len(v) for t in dirs for v in by_label(load_runs(dirs[t] / "results.json")).values()),
                        default=1)
        else:
            if args.seeds < 1:
                raise ConfigError("--seeds", None, f"must be >= 1 (got {args.seeds})")
            root = Path(args.out) if args.out else Path("runs") / f"reproduce-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
            dirs = run_all(root, args.seeds, args.jobs, trials, sensitivity=not args.no_sensitivity)
            seeds = args.seeds
    except ConfigError as exc:
        print(f"reproduce: config error: {exc}", file=sys.stderr)
        return 2
    if not dirs:
        print("reproduce: no results to report", file=sys.stderr)
        return 1
    command = "python -m gcs.trials.reproduce" + (f" --seeds {args.seeds}" if not args.from_runs else
                                                  f" --from-runs {args.from_runs}")
    from gcs.trials.beyond import reproduce_hook  # "Beyond the paper" (issue 10): its own module
    beyond = reproduce_hook(root, seeds, args.jobs, Path(args.doc).parent, reuse=bool(args.from_runs))
    doc = build_document(dirs, seeds=seeds, command=command,
                         wall_s=None if args.from_runs else time.monotonic() - t0, notes=NOTES)
    doc = doc + ("\n" + beyond if beyond else "")
    Path(args.doc).parent.mkdir(parents=True, exist_ok=True)
    Path(args.doc).write_text(doc, encoding="utf-8")
    print(f"reproduce: wrote {args.doc} (trial outputs in {root})")
    return 0



# ---- seeds 002 / 004: paper mode (ideal wrench plant) and the rig rows -----------------------------
# Kept in these functions; build_document / run_all call them through one hook each.

SEED002_TABLE1 = {"tsmc_gndob": (0.1418, 0.1471, 0.0346)}
SEED004_TABLE2 = {  # ISE, ITAE, MIA (deg), VTF, RMSEEFD, RMSEETD
    "seed004_pid": (2.3334, 2.4060, 19.5259, 3.3635, None, None),
    "seed004_adrc": (1.8498, 1.9539, 23.8298, 3.0931, 1.8140, 4.0141),
    "ppdsc": (1.6102, 1.2179, 22.3933, 2.9834, 1.5764, 3.2063),
    "ppaisc": (1.69476, 1.2330, 15.0335, 2.2569, 0.6319, 2.1411),
}
SEED002_004_PAPER_TRIALS = ("spiral_seed002_paper", "step_seed004_paper")
SEED002_004_RIG_TRIALS = ("spiral_quad2kg_18in", "hover_wind_onboard")
SEED002_004_NEW = ("tsmc_gndob", "ppdsc", "ppaisc", "seed004_pid", "seed004_adrc")


def _pct(ours: float | None, paper: float | None) -> str:
    if ours is None or paper is None or paper == 0:
        return "–"
    return f"{100.0 * (ours - paper) / paper:+.0f} %"


def seed002_paper_section(result: dict[str, Any]) -> str:
    """Markdown: seed 002 Table 1 against the paper-mode run (gcs.trials.ideal_plant)."""
    lines = ["| controller | RMS x (m) | RMS y (m) | RMS z (m) | paper x y z (m) | difference x / y / z |",
             "|---|---|---|---|---|---|"]
    for run in result.get("runs", []):
        m = run["metrics"]
        paper = SEED002_TABLE1.get(run["controller"])
        rms = m["rms_m"]
        diff = " / ".join(_pct(rms[i], paper[i]) for i in range(3)) if paper else "–"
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
            lines.append(f"| {run['controller']} | paper | " + " | ".join(_f(v, 4) for v in paper) + " |")
        lines.append(f"| `{run['controller']}` | paper mode | " + " | ".join(_f(m.get(k), 4) for k in keys) + " |")
        if paper:
            lines.append("| | difference | " + " | ".join(_pct(m.get(k), p) for k, p in zip(keys, paper)) + " |")
    return "\n".join(lines) + "\n"


def seed002_004_rig_section(runs_by_trial: dict[str, list[dict[str, Any]]]) -> str:
    """Markdown: the new controllers (and the others flown beside them) on the rig, fast mode."""
    lines = ["| trial | controller | RMS x y z (cm) | MaxAE x y z (cm) | ISE | MIA (deg) | crashed |",
             "|---|---|---|---|---|---|---|"]
    for trial, runs in runs_by_trial.items():
        for label, rs in by_label(runs).items():
            crashed = sum(1 for r in rs if r.get("crashed"))
            lines.append(f"| {trial} | `{label}` | {_vec3(rs, 'rms_cm')} | {_vec3(rs, 'max_cm')} | "
                         f"{_pm(metric_stats(rs, 'ise'), len(rs), 3)} | {_pm(metric_stats(rs, 'mia_deg'), len(rs), 1)} | "
                         f"{crashed}/{len(rs)} |")
    return "\n".join(lines) + "\n"


def seed002_004_sections(run_dirs: dict[str, Path]) -> list[str]:
    """The document's seed 002 / 004 parts (paper mode + rig), from what run_seed002_004 wrote."""
    parts: list[str] = []
    p2 = run_dirs.get("spiral_seed002_paper")
    if p2 is not None and (p2 / "ideal.json").exists():
        parts += ["## Seed 002 paper mode (`spiral_seed002_paper`, ideal wrench plant)", "",
                  "The control law against its own paper before the rig: a rigid body taking the commanded thrust"
                  " and torque directly, exact full state, 0.02 s step, station and attitude law in lock-step"
                  " (`gcs/trials/ideal_plant.py`; no MAVLink). Gains as printed; see the trial file for the unprinted"
                  " ones.", "", seed002_paper_section(json.loads((p2 / "ideal.json").read_text())), ""]
    p4 = run_dirs.get("step_seed004_paper")
    if p4 is not None and (p4 / "ideal.json").exists():
        parts += ["## Seed 004 paper mode (`step_seed004_paper`, ideal wrench plant)", "",
                  "Same runner, seed 004's vehicle, step to (1, 1, 1) with the constant disturbances read as"
                  " accelerations (seed 004 eq. 1); 0.002 s step (not printed). RMSEEFD / RMSEETD in m/s² and rad/s².",
                  "", seed004_paper_section(json.loads((p4 / "ideal.json").read_text())), ""]
    rig = {t: load_runs(run_dirs[t] / "results.json") for t in SEED002_004_RIG_TRIALS + ("seed002_004_hover_wind",
                                                                                         "seed002_004_step")
           if t in run_dirs and (run_dirs[t] / "results.json").exists()}
    if rig:
        parts += ["## Seeds 002 / 004 on the rig (fast mode)", "",
                  "Station halves of the laws over MAVLink with the PX4-like onboard attitude controller; the"
                  " `+onboard` rows fly the laws' attitude halves onboard instead (`[[run]] attitude_controller`,"
                  " `plant-sim serve --attitude-controller`; `hover_wind_onboard` is hover_wind on quad2kg_18in)."
                  " `spiral_quad2kg_18in` flies"
                  " seed 002's spiral on `quad2kg_18in` (18\" props, c = 0.032 m: ≈ 0.8 N·m of yaw against the"
                  " 0.6 N·m peak of eq. 71).", "", seed002_004_rig_section(rig), ""]
    return parts


def run_seed002_004(out_root: Path, seeds: int = 1, jobs: int | None = None) -> dict[str, Path]:
    """Paper mode for seeds 002/004 (ideal plant, results in DIR/ideal.json) and their rig trials."""
    import dataclasses

    from gcs.trials.cli import check_controllers, execute
    from gcs.trials.config import load_trial
    from gcs.trials.ideal_plant import run_trial

    dirs: dict[str, Path] = {}
    for name in SEED002_004_PAPER_TRIALS:
        out = out_root / name
        out.mkdir(parents=True, exist_ok=True)
        (out / "ideal.json").write_text(json.dumps(run_trial(name), indent=2))
        dirs[name] = out
    rig = [(t, load_trial(t)) for t in SEED002_004_RIG_TRIALS]
    hover = load_trial("hover_wind")
    rig.append(("seed002_004_hover_wind", dataclasses.replace(hover, name="hover_wind (seeds 002/004)")
                .select(list(SEED002_004_NEW))))
    step = load_trial("step_ma2022")
    rig.append(("seed002_004_step", dataclasses.replace(step, name="step_ma2022 (seeds 002/004)")
                .select(list(SEED002_004_NEW))))
    for name, cfg in rig:
        check_controllers(cfg)
        out = out_root / name
        execute(cfg, out, seeds=seeds, realtime=False, jobs=jobs, plots=False, quiet=True)
        if (out / "results.json").exists():
            dirs[name] = out
    return dirs


if __name__ == "__main__":
    sys.exit(main())
