"""Trial outputs: results.json (the DESIGN.md section 4 contract), Markdown and CSV tables.

results.json is written EXACTLY in the agreed schema::

    {"trial": str,
     "runs": [{"controller": str, "seed": int, "crashed": bool, "sim_s": float, "wall_s": float,
               "metrics": {"mae_cm": [x, y, z], "rms_cm": [x, y, z], "max_cm": [x, y, z],
                           "ise": f, "itae": f, "mia_deg": f, "vtf": f,
                           "rmse_force_est_N": f | null, "rmse_torque_est_Nm": f | null},
               "extra": {...}}]}

Anything beyond the contract (the run's label, crash reason, tlog path, control effort, ...) lives only
inside each run's ``extra`` object. :func:`validate_results` checks a parsed file against the schema.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.trials.metrics import RunMetrics, TrialRecord

METRIC_KEYS = ("mae_cm", "rms_cm", "max_cm", "ise", "itae", "mia_deg", "vtf",
               "rmse_force_est_N", "rmse_torque_est_Nm")
RUN_KEYS = ("controller", "seed", "crashed", "sim_s", "wall_s", "metrics")
VECTOR_METRICS = ("mae_cm", "rms_cm", "max_cm")
NULLABLE_METRICS = ("rmse_force_est_N", "rmse_torque_est_Nm")


@dataclass
class RunResult:
    """One scored run (one controller entry, one seed)."""

    controller: str                     # registry name
    label: str                          # table/plot label (differs from controller for variants)
    seed: int
    crashed: bool
    sim_s: float
    wall_s: float
    metrics: RunMetrics
    crash_reason: str | None = None
    tlog_path: str | None = None
    record: TrialRecord | None = None   # time series (not written to results.json)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        extra: dict[str, Any] = {"label": self.label, "crash_reason": self.crash_reason,
                                 "tlog": self.tlog_path}
        extra.update({k: _finite_or_none(v) for k, v in self.metrics.extra.items()})
        extra.update(self.extra)
        return {
            "controller": self.controller,
            "seed": int(self.seed),
            "crashed": bool(self.crashed),
            "sim_s": float(self.sim_s),
            "wall_s": float(self.wall_s),
            "metrics": _json_safe(self.metrics.to_json()),
            "extra": _json_safe(extra),
        }


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _json_safe(obj: Any) -> Any:
    """NaN/inf are not JSON: they become null (a crashed run with an empty window, for example)."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def results_document(trial_name: str, runs: list[RunResult]) -> dict[str, Any]:
    return {"trial": trial_name, "runs": [r.to_json() for r in runs]}


def validate_results(doc: Any) -> list[str]:
    """Problems of a parsed results.json against the DESIGN.md schema (empty list = valid)."""
    problems: list[str] = []
    if not isinstance(doc, dict):
        return ["top level must be an object"]
    extra_top = set(doc) - {"trial", "runs"}
    if extra_top:
        problems.append(f"unexpected top-level keys: {sorted(extra_top)}")
    if not isinstance(doc.get("trial"), str):
        problems.append("'trial' must be a string")
    runs = doc.get("runs")
    if not isinstance(runs, list):
        return problems + ["'runs' must be a list"]
    for i, run in enumerate(runs):
        where = f"runs[{i}]"
        if not isinstance(run, dict):
            problems.append(f"{where} must be an object")
            continue
        unknown = set(run) - set(RUN_KEYS) - {"extra"}
        if unknown:
            problems.append(f"{where}: unexpected keys {sorted(unknown)} (extras belong in 'extra')")
        for key in RUN_KEYS:
            if key not in run:
                problems.append(f"{where}: missing '{key}'")
        if "controller" in run and not isinstance(run["controller"], str):
            problems.append(f"{where}.controller must be a string")
        if "seed" in run and (isinstance(run["seed"], bool) or not isinstance(run["seed"], int)):
            problems.append(f"{where}.seed must be an integer")
        if "crashed" in run and not isinstance(run["crashed"], bool):
            problems.append(f"{where}.crashed must be true/false")
        for key in ("sim_s", "wall_s"):
            if key in run and (isinstance(run[key], bool) or not isinstance(run[key], (int, float))):
                problems.append(f"{where}.{key} must be a number")
        if "extra" in run and not isinstance(run["extra"], dict):
            problems.append(f"{where}.extra must be an object")
        m = run.get("metrics")
        if not isinstance(m, dict):
            problems.append(f"{where}.metrics must be an object")
            continue
        if set(m) != set(METRIC_KEYS):
            problems.append(f"{where}.metrics keys {sorted(m)} != {sorted(METRIC_KEYS)}")
        for key in VECTOR_METRICS:
            v = m.get(key)
            if not (isinstance(v, list) and len(v) == 3
                    and all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in v)):
                problems.append(f"{where}.metrics.{key} must be a list of 3 numbers")
        for key in ("ise", "itae", "mia_deg", "vtf"):
            v = m.get(key)
            if not (v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))):
                problems.append(f"{where}.metrics.{key} must be a number")
        for key in NULLABLE_METRICS:
            v = m.get(key)
            if not (v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))):
                problems.append(f"{where}.metrics.{key} must be a number or null")
    return problems


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON via a temporary file + rename, so a reader never sees half a file."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, path)


# --- aggregation and tables ----------------------------------------------------------------------

@dataclass
class Aggregate:
    """Mean and standard deviation over the seeds of one label (std = 0 for a single seed)."""

    label: str
    controller: str
    n: int
    crashed: int
    mean: dict[str, Any]
    std: dict[str, Any]


def _stack(values: list[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def aggregate(runs: list[RunResult]) -> list[Aggregate]:
    """Group runs by label (in first-seen order) and average every metric over the seeds."""
    groups: "OrderedDict[str, list[RunResult]]" = OrderedDict()
    for r in runs:
        groups.setdefault(r.label, []).append(r)
    out = []
    for label, rs in groups.items():
        mean: dict[str, Any] = {}
        std: dict[str, Any] = {}
        docs = [r.metrics.to_json() for r in rs]
        for key in METRIC_KEYS:
            if key in VECTOR_METRICS:
                arr = np.array([[np.nan if x is None else x for x in d[key]] for d in docs], dtype=float)
                mean[key] = list(np.nanmean(arr, axis=0)) if np.any(np.isfinite(arr)) else [math.nan] * 3
                std[key] = list(np.nanstd(arr, axis=0)) if np.any(np.isfinite(arr)) else [math.nan] * 3
            else:
                arr = _stack([d[key] for d in docs])
                if np.any(np.isfinite(arr)):
                    mean[key] = float(np.nanmean(arr))
                    std[key] = float(np.nanstd(arr))
                else:
                    mean[key] = None
                    std[key] = None
        effort = _stack([r.metrics.extra.get("effort_N") for r in rs])
        mean["effort_N"] = float(np.nanmean(effort)) if np.any(np.isfinite(effort)) else None
        std["effort_N"] = float(np.nanstd(effort)) if np.any(np.isfinite(effort)) else None
        out.append(Aggregate(label, rs[0].controller, len(rs), sum(r.crashed for r in rs), mean, std))
    return out


def baseline_label(aggs: list[Aggregate]) -> str | None:
    """The PI row the wind-axis ratios are taken against (label 'pi', else the first 'pi' controller)."""
    for a in aggs:
        if a.label == "pi":
            return a.label
    for a in aggs:
        if a.controller == "pi":
            return a.label
    return None


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}f}"


def _fmt_pm(mean: Any, std: Any, n: int, digits: int = 2) -> str:
    if n > 1 and std is not None and not (isinstance(std, float) and not math.isfinite(std)):
        return f"{_fmt(mean, digits)}±{_fmt(std, digits)}"
    return _fmt(mean, digits)


def _vec(mean: list[float], std: list[float], n: int) -> str:
    return " ".join(_fmt_pm(m, s, n) for m, s in zip(mean, std))


def table_rows(aggs: list[Aggregate]) -> tuple[list[str], list[list[str]]]:
    """Header and rows (strings) of the comparison table; ratio = MaxAE_y / MaxAE_y of PI."""
    base = baseline_label(aggs)
    base_y = None
    if base is not None:
        base_y = next(a for a in aggs if a.label == base).mean["max_cm"][1]
    header = ["controller", "seeds", "MAE x y z (cm)", "RMS x y z (cm)", "MaxAE x y z (cm)",
              "MaxAE_y / PI", "ISE (m²s)", "ITAE (m s²)", "MIA (deg)", "VTF (N²)",
              "RMSE F̂ (N)", "RMSE τ̂ (N m)", "effort (N)", "crashed"]
    rows = []
    for a in aggs:
        ratio = (a.mean["max_cm"][1] / base_y) if base_y and math.isfinite(base_y) and base_y > 0 else None
        rows.append([
            a.label, str(a.n),
            _vec(a.mean["mae_cm"], a.std["mae_cm"], a.n),
            _vec(a.mean["rms_cm"], a.std["rms_cm"], a.n),
            _vec(a.mean["max_cm"], a.std["max_cm"], a.n),
            _fmt(ratio),
            _fmt_pm(a.mean["ise"], a.std["ise"], a.n, 4),
            _fmt_pm(a.mean["itae"], a.std["itae"], a.n, 4),
            _fmt_pm(a.mean["mia_deg"], a.std["mia_deg"], a.n),
            _fmt_pm(a.mean["vtf"], a.std["vtf"], a.n, 4),
            _fmt_pm(a.mean["rmse_force_est_N"], a.std["rmse_force_est_N"], a.n, 3),
            _fmt_pm(a.mean["rmse_torque_est_Nm"], a.std["rmse_torque_est_Nm"], a.n, 4),
            _fmt_pm(a.mean["effort_N"], a.std["effort_N"], a.n, 3),
            f"{a.crashed}/{a.n}",
        ])
    return header, rows


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def text_table(header: list[str], rows: list[list[str]], columns: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 13)) -> str:
    """A plain fixed-width table for the terminal (a subset of the columns)."""
    hdr = [header[i] for i in columns]
    body = [[r[i] for i in columns] for r in rows]
    widths = [max(len(h), *(len(b[j]) for b in body)) if body else len(h) for j, h in enumerate(hdr)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*hdr), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*b) for b in body]
    return "\n".join(lines) + "\n"


def csv_table(runs: list[RunResult]) -> str:
    """One CSV row per run, numbers unformatted (for spreadsheets and scripts)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["label", "controller", "seed", "crashed", "sim_s", "wall_s",
                "mae_x_cm", "mae_y_cm", "mae_z_cm", "rms_x_cm", "rms_y_cm", "rms_z_cm",
                "max_x_cm", "max_y_cm", "max_z_cm", "ise", "itae", "mia_deg", "vtf",
                "rmse_force_est_N", "rmse_torque_est_Nm", "effort_N", "crash_reason"])
    for r in runs:
        m = r.metrics.to_json()
        cells = [r.label, r.controller, r.seed, r.crashed, f"{r.sim_s:.3f}", f"{r.wall_s:.3f}"]
        for key in VECTOR_METRICS:
            cells += [_num(x) for x in m[key]]
        cells += [_num(m[k]) for k in ("ise", "itae", "mia_deg", "vtf", "rmse_force_est_N", "rmse_torque_est_Nm")]
        cells += [_num(r.metrics.extra.get("effort_N")), r.crash_reason or ""]
        w.writerow(cells)
    return buf.getvalue()


def _num(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{float(v):.6g}"


def write_outputs(out_dir: Path, trial_name: str, runs: list[RunResult], *, header_note: str = "") -> dict[str, Path]:
    """Write results.json, table.md and table.csv into ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = results_document(trial_name, runs)
    problems = validate_results(doc)
    if problems:  # a bug here must not silently produce a file other tools misread
        raise RuntimeError("results.json would break the schema: " + "; ".join(problems))
    paths = {"results": out_dir / "results.json", "table_md": out_dir / "table.md",
             "table_csv": out_dir / "table.csv"}
    write_json_atomic(paths["results"], doc)
    header, rows = table_rows(aggregate(runs))
    md = f"# Trial `{trial_name}`\n\n"
    if header_note:
        md += header_note.rstrip() + "\n\n"
    md += markdown_table(header, rows)
    paths["table_md"].write_text(md, encoding="utf-8")
    paths["table_csv"].write_text(csv_table(runs), encoding="utf-8")
    return paths
