"""PNG plots of a trial (matplotlib, Agg backend: no display needed).

- ``position_error.png``: e = p_true - p_ref per axis (cm) against time, one line per controller;
- ``force_estimate.png``: each estimating controller's F̂_d against the sim's true disturbance force
  (world NED, N), per axis;
- ``torque_estimate.png``: the onboard attitude ESO's torque estimate against the true torque
  (body FRD, N m), when any run estimated torque;
- ``error_bars.png``: MAE / RMS / MaxAE per axis and controller (cm), mean over seeds with std bars.

Only the first seed of each label is drawn in the time plots (campaigns would be unreadable otherwise).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs.trials.metrics import has_estimate  # noqa: E402
from gcs.trials.report import RunResult, aggregate  # noqa: E402

AXES = ("x (N)", "y (E)", "z (D)")


def _first_per_label(runs: list[RunResult]) -> list[RunResult]:
    seen: dict[str, RunResult] = {}
    for r in runs:
        if r.record is not None and r.label not in seen:
            seen[r.label] = r
    return list(seen.values())


def _shade_window(ax, window_s: tuple[float, float] | None) -> None:
    if window_s is not None:
        ax.axvspan(window_s[0], window_s[1], color="0.93", zorder=0)


def _label_time_axes(axes, window_s: tuple[float, float] | None, ylabels: list[str], legend_ncol: int) -> None:
    """The three stacked per-axis time plots: metrics window shaded, labels, grid, one legend."""
    for ax, ylabel in zip(axes, ylabels):
        _shade_window(ax, window_s)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(loc="upper left", fontsize=7, ncol=legend_ncol)


def _save(fig, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_position_error(runs: list[RunResult], path: Path, window_s: tuple[float, float] | None = None,
                        title: str = "") -> Path:
    shown = _first_per_label(runs)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for r in shown:
        rec = r.record
        err_cm = (rec.position_ned - rec.reference_ned) * 100.0
        for i, ax in enumerate(axes):
            ax.plot(rec.t, err_cm[:, i], lw=0.9, label=r.label)
    _label_time_axes(axes, window_s, [f"error {a} (cm)" for a in AXES], legend_ncol=4)
    return _save(fig, path, title or "position error (true - reference), shaded: metrics window")


def _plot_estimates(runs: list[RunResult], path: Path, est_attr: str, true_attr: str, unit: str,
                    frame: str, window_s: tuple[float, float] | None, title: str) -> Path | None:
    shown = [r for r in _first_per_label(runs) if has_estimate(getattr(r.record, est_attr))]
    if not shown:
        return None
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    truth_drawn = False
    for r in shown:
        rec = r.record
        est = getattr(rec, est_attr)
        for i, ax in enumerate(axes):
            ax.plot(rec.t, est[:, i], lw=0.9, label=f"{r.label} estimate")
        if not truth_drawn:
            truth = getattr(rec, true_attr)
            for i, ax in enumerate(axes):
                ax.plot(rec.t, truth[:, i], color="k", lw=1.4, ls="--", label="true (sim)", zorder=5)
            truth_drawn = True
    _label_time_axes(axes, window_s, [f"{frame} {c} ({unit})" for c in "xyz"], legend_ncol=3)
    return _save(fig, path, title)


def plot_error_bars(runs: list[RunResult], path: Path, title: str = "") -> Path:
    aggs = aggregate(runs)
    labels = [a.label for a in aggs]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5), sharey=False)
    width = 0.8 / 3
    x = np.arange(len(aggs))
    for k, (key, name) in enumerate((("mae_cm", "MAE"), ("rms_cm", "RMS"), ("max_cm", "MaxAE"))):
        ax = axes[k]
        for i in range(3):
            mean = [a.mean[key][i] for a in aggs]
            std = [a.std[key][i] if a.n > 1 else 0.0 for a in aggs]
            ax.bar(x + (i - 1) * width, mean, width, yerr=std, label=AXES[i], capsize=2)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=45, ha="right", fontsize=8)
        ax.set_title(f"{name} (cm)")
        ax.grid(True, axis="y", lw=0.3)
    axes[0].legend(fontsize=8)
    return _save(fig, path, title or "per-axis position error")


def write_plots(out_dir: Path, runs: list[RunResult], window_s: tuple[float, float] | None = None,
                trial_name: str = "") -> list[Path]:
    """Write every plot that has data; returns the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if any(r.record is not None for r in runs):
        written.append(plot_position_error(runs, out_dir / "position_error.png", window_s,
                                           f"{trial_name}: position error (true - reference)"))
        p = _plot_estimates(runs, out_dir / "force_estimate.png", "force_est_ned_N", "force_true_ned_N", "N",
                            "force NED", window_s, f"{trial_name}: estimated vs true disturbance force")
        if p:
            written.append(p)
        p = _plot_estimates(runs, out_dir / "torque_estimate.png", "torque_est_frd_Nm", "torque_true_frd_Nm",
                            "N m", "torque FRD", window_s, f"{trial_name}: estimated vs true disturbance torque")
        if p:
            written.append(p)
    if runs:
        written.append(plot_error_bars(runs, out_dir / "error_bars.png", f"{trial_name}: MAE / RMS / MaxAE"))
    return written
