"""Beyond the paper (issue 10): the delay-aware and L1/INDI controllers on hover_wind, their
robustness to a rig that differs from the station's model, and a held-out wind.

Mismatch runs: the station keeps its model (the trial's 40 ms uplink, the vehicle preset's mass and
ESC τ) while the simulated vehicle flies another one: the true uplink delay of the pipe, the true mass
or the true ESC lag. ``run_mismatch`` does one run that way (fast lock-step), by giving
the simulated vehicle other parameters than the station's (``TrialVehicle.params`` vs ``nominal``)
and ``gcs.trials.fast`` a different link for the sim side only, for the duration of the run.

    python -m gcs.trials.beyond --seeds 3 [--out DIR]      # runs everything, prints the section
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

BEYOND_CONTROLLERS = ("pi", "pi_do", "pi_pred_do", "l1_ac", "indi", "best_pred")
BEST = "best_pred"
HELD_OUT_TRIAL = "hover_wind_8ms_x"
DELAYS_MS = (20.0, 40.0, 60.0, 80.0)
CASES: tuple[tuple[str, dict[str, float]], ...] = (
    ("nominal", {}),
    ("uplink 20 ms", {"uplink_delay_s": 0.020}),
    ("uplink 60 ms", {"uplink_delay_s": 0.060}),
    ("uplink 80 ms", {"uplink_delay_s": 0.080}),
    ("mass -20 %", {"mass_scale": 0.8}),
    ("mass +20 %", {"mass_scale": 1.2}),
    ("ESC tau 0.05 s", {"esc_tau_s": 0.05}),
    ("ESC tau 0.15 s", {"esc_tau_s": 0.15}),
)


@contextlib.contextmanager
def sim_side(uplink_delay_s: float | None = None):
    """While active, the fast runs' pipe delays the uplink by ``uplink_delay_s`` (s) while the station
    is still told the trial's delay."""
    from gcs.trials import fast

    orig_link = fast.link_impairments

    def link(cfg, seed):
        if uplink_delay_s is not None:
            cfg = dataclasses.replace(cfg, link=dataclasses.replace(cfg.link, uplink_delay_s=uplink_delay_s))
        return orig_link(cfg, seed)

    fast.link_impairments = link
    try:
        yield
    finally:
        fast.link_impairments = orig_link


def sim_vehicle_variant(cfg, mass_scale: float | None = None, esc_tau_s: float | None = None):
    """``cfg`` whose simulated vehicle has the mass × ``mass_scale`` and the ESC up-lag ``esc_tau_s`` (s;
    the down-lag keeps its ratio), while the station keeps the preset (``cfg.vehicle.nominal``)."""
    p = cfg.vehicle.params
    changes: dict[str, Any] = {}
    if mass_scale is not None:
        changes["mass_kg"] = p.mass_kg * mass_scale
    if esc_tau_s is not None:
        changes["esc_tau_up_s"] = esc_tau_s
        changes["esc_tau_down_s"] = esc_tau_s * p.esc_tau_down_s / p.esc_tau_up_s
    if not changes:
        return cfg
    return dataclasses.replace(cfg, vehicle=cfg.vehicle.with_sim_params(dataclasses.replace(p, **changes)))


def run_mismatch(trial: str, controller: str, seed: int, case: dict[str, float]) -> dict[str, Any]:
    """One fast run of ``controller`` in ``trial`` with the sim-side changes of ``case``."""
    from gcs.trials.config import load_trial
    from gcs.trials.fast import run_fast

    cfg = load_trial(trial).select([controller])
    cfg = sim_vehicle_variant(cfg, case.get("mass_scale"), case.get("esc_tau_s"))
    with sim_side(case.get("uplink_delay_s")):
        res = run_fast(cfg, cfg.entries[0], seed)
    m = res.metrics
    return {"controller": controller, "seed": seed, "crashed": bool(res.crashed), "case": dict(case),
            "mae_cm": list(m.mae_cm), "rms_cm": list(m.rms_cm), "max_cm": list(m.max_cm),
            "quiet_rms_cm_y": (res.extra or {}).get("quiet_rms_cm_y", m.extra.get("quiet_rms_cm_y"))}


def _task(args):
    return run_mismatch(*args)


def run_grid(trial: str, controllers, seeds: int, cases, jobs: int = 2) -> list[dict[str, Any]]:
    tasks = [(trial, c, s, case) for _, case in cases for c in controllers for s in range(1, seeds + 1)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_task, tasks))


def _key(case: dict[str, float]) -> str:
    return json.dumps(case, sort_keys=True)


def _stats(rows, controller, case, metric, axis=1):
    vals = [r[metric][axis] if isinstance(r[metric], list) else r[metric]
            for r in rows if r["controller"] == controller and _key(r["case"]) == _key(case)]
    vals = [v for v in vals if v is not None]
    if not vals:
        return None, None
    mean = sum(vals) / len(vals)
    std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
    return mean, std


def _crashes(rows, controller, case) -> int:
    return sum(1 for r in rows if r["controller"] == controller and _key(r["case"]) == _key(case) and r["crashed"])


def hover_table(rows, controllers) -> str:
    base = _stats(rows, "pi", {}, "max_cm")[0]
    base_mae = _stats(rows, "pi", {}, "mae_cm")[0]
    out = ["| controller | MaxAE_y (cm) | MAE_y (cm) | MaxAE_y / PI | MAE_y / PI | still-air RMS_y (cm) | crashed |",
           "|---|---|---|---|---|---|---|"]
    for c in controllers:
        mx, sx = _stats(rows, c, {}, "max_cm")
        ma, sa = _stats(rows, c, {}, "mae_cm")
        q, _ = _stats(rows, c, {}, "quiet_rms_cm_y", None)
        out.append(f"| `{c}` | {mx:.2f} ± {sx:.2f} | {ma:.2f} ± {sa:.2f} | {mx / base:.2f} | {ma / base_mae:.2f} | "
                   f"{q:.3f} | {_crashes(rows, c, {})} |")
    return "\n".join(out)


def robustness_table(rows, controllers, cases) -> str:
    out = ["| case | " + " | ".join(f"`{c}`" for c in controllers) + " |",
           "|---|" + "---|" * len(controllers)]
    for label, case in cases:
        base = _stats(rows, "pi", case, "max_cm")[0]
        cells = []
        for c in controllers:
            mx, _ = _stats(rows, c, case, "max_cm")
            n = _crashes(rows, c, case)
            cell = "–" if mx is None else f"{mx:.2f}" + (f" ({mx / base:.2f})" if base and c != "pi" else "")
            cells.append(cell + (f" ✗{n}" if n else ""))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def delay_plot(rows, controllers, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for c in controllers:
        xs, ys = [], []
        for d in DELAYS_MS:
            case = {} if d == 40.0 else {"uplink_delay_s": d / 1000.0}
            mx, _ = _stats(rows, c, case, "max_cm")
            if mx is not None:
                xs.append(d - 40.0)
                ys.append(mx)
        ax.plot(xs, ys, marker="o", label=c)
    ax.set_xlabel("true uplink delay − configured 40 ms (ms)")
    ax.set_ylabel("MaxAE_y (cm)")
    ax.set_title("hover_wind: wind-axis peak error against delay mismatch")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def design_note() -> str:
    from gcs.control.registry import make_controller

    c = make_controller(BEST, 1.5, uplink_delay=0.04)
    d = c.design
    g = c.key_gains()
    return (f"`{BEST}`'s rule (gcs/control/delay_design.py) gives tr95 = {d.tr95_s:g} s, DO f = {d.observer_hz:g} Hz, "
            f"felt-force gain kf = {g['kf']:.3f}: phase margin {d.nominal_pm_deg:.1f}° with the model matched, "
            f"{d.worst_pm_deg:.1f}° in its worst robustness case ({d.worst_case}).")


def reproduce_hook(root: Path, seeds: int, jobs: int | None, doc_dir: Path, reuse: bool = False) -> str:
    """For gcs.trials.reproduce: the section's Markdown (``root/beyond/beyond.md`` when reusing runs),
    its plot copied beside the document."""
    import shutil

    out = Path(root) / "beyond"
    if reuse:
        md = out / "beyond.md"
        if not md.exists():
            return ""
        text = md.read_text()
    else:
        text = beyond_section(out, seeds, jobs or 2)
        (out / "beyond.md").write_text(text + "\n")
    png = out / PLOT_NAME
    if png.exists():
        Path(doc_dir).mkdir(parents=True, exist_ok=True)
        shutil.copy(png, Path(doc_dir) / PLOT_NAME)
    return text


PLOT_NAME = "beyond_delay_mismatch.png"


def beyond_section(out_root: Path, seeds: int = 3, jobs: int = 2, rows=None, held=None) -> str:
    """Run hover_wind (nominal + every mismatch case) and the held-out wind; return the Markdown section.
    ``rows``/``held``: reuse earlier runs (the lists of run_grid) instead of running."""
    out_root = Path(out_root)
    t0 = time.perf_counter()
    if rows is None:
        rows = run_grid("hover_wind", BEYOND_CONTROLLERS, seeds, CASES, jobs)
    if held is None:
        held = run_grid(HELD_OUT_TRIAL, BEYOND_CONTROLLERS, seeds, (("nominal", {}),), jobs)
    (out_root / "beyond.json").parent.mkdir(parents=True, exist_ok=True)
    (out_root / "beyond.json").write_text(json.dumps({"hover_wind": rows, HELD_OUT_TRIAL: held}, indent=1))
    plot = delay_plot(rows, BEYOND_CONTROLLERS, out_root / PLOT_NAME)
    wall = time.perf_counter() - t0
    parts = [
        "## Beyond the paper",
        "",
        "Controllers that know the delays (issue 10), fast mode, seeds 1–" + str(seeds) + ". "
        "`pi_pred_do`: PI on the state predicted over the uplink delay + delay-aware DO; `l1_ac`: PI + L1 "
        "adaptive; `indi`: the PI rule's state feedback without its integrator (the increment acts as the integral) + incremental force on the filtered measured acceleration; `best_pred`: "
        "predicted PI with felt-force feedback + delay-aware DO, parameters from the phase-margin rule. "
        + design_note(),
        "",
        "### hover_wind",
        "",
        hover_table(rows, BEYOND_CONTROLLERS),
        "",
        "### How far below PI any causal station controller can go (the target of issue 10)",
        "",
        "Issue 10 asks for MaxAE_y ≤ 0.25 × PI and MAE_y ≤ 0.20 × PI. `bench/disturbance_bound.py` flies "
        "hover_wind with PI's feedback plus the simulator's *true* aerodynamic force as u_d (a perfect, "
        "zero-lag estimate, which no station has): MaxAE_y 0.24 × PI (per seed 0.28 / 0.21 / 0.23) and "
        "MAE_y 0.30 × PI; an oracle only 50 ms late gives 0.31 / 0.38, and without any uplink delay MAE_y "
        "is still 0.22. Only knowing the wind ahead (0.1 s of preview: 0.09 / 0.15) goes below both. So "
        "the MAE_y target is out of reach of every causal estimator with these feedback laws, and the "
        "MaxAE_y target needs a zero-lag estimate: the residual is set by the actuation path (≈ 0.15 s "
        "of equivalent dead time) and the feedback's recovery, not by estimation. Method and the whole "
        "table: [BEYOND_BOUND.md](BEYOND_BOUND.md).",
        "",
        "### Robustness (station configured for 40 ms, mk_quad's mass and ESC τ; the sim flies the case)",
        "",
        "MaxAE_y in cm (ratio to `pi` in the same case); ✗n = n crashed runs.",
        "",
        robustness_table(rows, BEYOND_CONTROLLERS, CASES),
        "",
        f"![MaxAE_y against delay mismatch]({plot.name})",
        "",
        f"### Held out: `{HELD_OUT_TRIAL}` (fans at 8 m/s along x with turbulence, never used in the design)",
        "",
        _held_table(held),
        "",
        f"({len(rows) + len(held)} runs, {wall:.0f} s wall.)",
    ]
    return "\n".join(parts)


def _held_table(rows) -> str:
    base = _stats(rows, "pi", {}, "max_cm", 0)[0]
    base_mae = _stats(rows, "pi", {}, "mae_cm", 0)[0]
    out = ["| controller | MaxAE_x (cm) | MAE_x (cm) | MaxAE_x / PI | MAE_x / PI | MaxAE_y (cm) | crashed |",
           "|---|---|---|---|---|---|---|"]
    for c in BEYOND_CONTROLLERS:
        mx, sx = _stats(rows, c, {}, "max_cm", 0)
        ma, _ = _stats(rows, c, {}, "mae_cm", 0)
        my, _ = _stats(rows, c, {}, "max_cm", 1)
        out.append(f"| `{c}` | {mx:.2f} ± {sx:.2f} | {ma:.2f} | {mx / base:.2f} | {ma / base_mae:.2f} | {my:.2f} | "
                   f"{_crashes(rows, c, {})} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Beyond the paper: run and print the section")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="runs/beyond")
    args = ap.parse_args(argv)
    text = beyond_section(Path(args.out), args.seeds, args.jobs)
    (Path(args.out) / "beyond.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
